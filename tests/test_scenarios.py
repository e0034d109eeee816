"""The named scenarios and their walkers: exact velocities, realistic speeds,
complete specifications, and closed-loop episodes with the camera and the EKF
that stay finite and never bring the robot within d_stop - 5 cm of the person."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples
from scipy.integrate import quad

from interception.people import walkers
from interception.simulation import metrics
from interception.simulation import simulation
from interception.simulation import scenarios
from interception.control.controller import ControllerConfig
from interception.simulation.sensing import EstimationConfig

REQUIRED = ("straight", "sine-low", "sine-high", "circle", "stationary", "stop-and-go", "u-turn", "recorded")
NAMES = list(scenarios.SCENARIOS)
#: Extra walkers, beyond the registry's, for the derivative checks.
EXTRA = [
    walkers.SineWalker(start=(1.0, -2.0), heading=0.4, speed=1.3, amplitude=1.0, frequency=0.7),
    walkers.CircleWalker(start=(-3.0, 1.0), heading=2.0, speed=1.0, radius=2.5, turn=1),
    walkers.StopAndGoWalker(start=(0.0, 0.0), heading=-1.0, speed=1.4, walk=0.0, pause=0.0, ramp=1.3),
    walkers.UTurnWalker(start=(2.0, 2.0), heading=3.0, speed=1.0, turn_after=0.0, radius=2.0, turn=1),
]
ALL_WALKERS = [scenarios.get(n).walker for n in NAMES] + EXTRA


def test_the_registry_has_the_named_scenarios():
    assert set(REQUIRED) <= set(NAMES)
    assert scenarios.TABLE_I == ("straight", "sine-low", "sine-high", "circle")


@pytest.mark.parametrize("name", NAMES)
def test_scenarios_are_fully_specified(name):
    s = scenarios.get(name)
    assert s.name == name and len(s.description) > 60
    assert len(s.robot_start) == 3 and all(math.isfinite(x) for x in s.robot_start)
    assert isinstance(s.controller, ControllerConfig) and isinstance(s.estimation, EstimationConfig)
    assert isinstance(s.seed, int) and s.duration > 0
    assert type(s.walker).__doc__


def test_table_walkers_share_the_straight_geometry():
    """As in the paper: same robot start, same person start and mean heading, same beta."""
    ref = scenarios.get("straight")
    p0, v0 = ref.walker.state(0.0)
    for name in scenarios.TABLE_I:
        s = scenarios.get(name)
        assert s.robot_start == ref.robot_start and s.controller.beta == ref.controller.beta
        np.testing.assert_allclose(s.walker.state(0.0)[0], p0, atol=1e-12)
        assert s.walker.heading == pytest.approx(ref.walker.heading)


@pytest.mark.parametrize("walker", ALL_WALKERS, ids=lambda w: type(w).__name__)
def test_velocity_is_the_exact_derivative_of_the_position(walker):
    """The integral of the velocity (adaptive quadrature, 1e-12) equals the
    change of position, over windows that cross every phase of the walkers."""
    for a, b in [(0.0, 1.7), (1.3, 5.9), (0.2, 14.0), (9.0, 25.0)]:
        change = walker.state(b)[0] - walker.state(a)[0]
        for i in range(2):
            points = np.linspace(a, b, 40)[1:-1]  # help quad past the phase boundaries (and spline knots)
            knots = getattr(walker, "t", np.array([]))
            points = np.union1d(points, knots[(knots > a) & (knots < b)])
            integral = quad(lambda t: walker.state(t)[1][i], a, b, limit=400, points=points,
                            epsabs=1e-12, epsrel=1e-12)[0]
            assert integral == pytest.approx(change[i], abs=1e-9)


@pytest.mark.parametrize("walker", ALL_WALKERS, ids=lambda w: type(w).__name__)
def test_states_on_a_grid_equal_state_at_each_time(walker):
    t = np.linspace(-0.5, 30.0, 301)
    positions, velocities = walker.states(t)
    assert positions.shape == velocities.shape == (t.size, 2)
    for k in range(0, t.size, 7):
        p, v = walker.state(t[k])
        np.testing.assert_allclose(positions[k], p, rtol=0, atol=1e-12)
        np.testing.assert_allclose(velocities[k], v, rtol=0, atol=1e-12)


@pytest.mark.parametrize("name", [n for n in NAMES if n != "stationary"])
def test_people_walk_at_realistic_speeds(name):
    """1.0-1.4 m/s while walking (the stop-and-go walker also stands; the
    recorded person's mean speed is checked, their spline's speed varies)."""
    w = scenarios.get(name).walker
    low, high = walkers.WALKING_SPEEDS
    speed = np.hypot(*w.states(np.linspace(0, 30, 3001))[1].T)
    if name == "recorded":
        assert low <= w.speed <= high
    elif name == "stop-and-go":
        assert speed.max() == pytest.approx(w.speed) and low <= w.speed <= high and speed.min() == 0.0
    else:
        assert low <= speed.min() and speed.max() <= high


def test_sine_speed_peaks_as_documented():
    w = scenarios.get("sine-high").walker
    speed = np.hypot(*w.states(np.linspace(0, 10, 10001))[1].T)
    assert speed.max() == pytest.approx(w.peak_speed, rel=1e-6) and speed.min() == pytest.approx(w.speed)


def test_with_speed_changes_the_speed_not_the_path():
    s = scenarios.get("recorded")
    faster = s.with_speed(1.3)
    assert faster.walker.speed == pytest.approx(1.3)
    np.testing.assert_allclose(faster.walker.xy, s.walker.xy)
    assert scenarios.get("circle").with_speed(1.0).walker.speed == 1.0
    assert scenarios.get("stationary").with_speed(1.0).walker == scenarios.get("stationary").walker


@pytest.mark.parametrize("make", [
    lambda: walkers.SineWalker(speed=-1.0), lambda: walkers.SineWalker(frequency=float("nan")),
    lambda: walkers.CircleWalker(radius=0.0), lambda: walkers.CircleWalker(turn=2),
    lambda: walkers.StopAndGoWalker(ramp=0.0), lambda: walkers.UTurnWalker(radius=-1.0),
    lambda: walkers.RecordedWalker([0, 1, 2], [[0, 0], [1, 0], [2, 0]]),
    lambda: walkers.RecordedWalker([0, 1, 1, 2], [[0, 0], [1, 0], [2, 0], [3, 0]]),
])
def test_bad_walker_parameters_are_refused(make):
    with pytest.raises(ValueError):
        make()


def test_the_stop_is_latched_after_arrival():
    """With a noisy estimate the robot keeps its place once it has arrived."""
    s = scenarios.get("sine-low")
    ep = simulation.simulate(s, sensing=s.sensing())
    k = ep.arrival_index
    assert k is not None
    np.testing.assert_allclose(ep.pose[k + 1:, :2], np.broadcast_to(ep.pose[k + 1, :2], ep.pose[k + 1:, :2].shape),
                               atol=1e-12)
    assert set(ep.mode[k:]) == {"stop"} and np.all(ep.command[k:, 0] == 0.0)


def _finite(m):
    for key in ("heading_error_deg", "min_distance_m", "path_length_m", "duration_s"):
        assert math.isfinite(m[key]), key
    for key in ("arrival_time_s", "approach_angle_error_deg"):
        assert m[key] is None or math.isfinite(m[key]), key


@pytest.mark.parametrize("name", NAMES)
@settings(max_examples=examples(4))
@given(seed=st.integers(0, 2 ** 31 - 1), speed=st.floats(*walkers.WALKING_SPEEDS))
def test_every_scenario_runs_and_keeps_its_distance(name, seed, speed):
    """Camera + EKF in the loop, any seed, any walking speed in 1.0-1.4 m/s:
    finite metrics, and the person is never closer than d_stop - 5 cm."""
    s = scenarios.get(name).with_speed(speed).replace(seed=seed)
    ep = simulation.simulate(s, sensing=s.sensing())
    m = ep.metrics
    _finite(m)
    assert np.all(np.isfinite(ep.pose)) and np.all(np.isfinite(ep.command))
    assert m["min_distance_m"] >= m["d_stop_m"] - 0.05, (name, seed, speed, m)
    assert metrics.failure(ep) in (None, *metrics.FAILURES)


@pytest.mark.parametrize("name", ["straight", "sine-low", "circle", "stop-and-go", "u-turn", "recorded",
                                  "stationary"])
def test_scenarios_are_intercepted_with_perfect_sensing(name):
    """The reconstructed scenarios are solvable: with the true state each is
    intercepted (sine-high is the exception the table discusses)."""
    m = simulation.simulate(scenarios.get(name)).metrics
    assert m["intercepted"], m
