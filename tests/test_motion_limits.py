"""The base's motion limits: linear and angular acceleration, and no reversing.

Without them (the default) the commands jump: on the default scenario v changed
by 1.45 m/s and omega by 3 rad/s within one 20 ms step, and the robot reversed
at -1.0 m/s. With them, every change of the command is within a_max T and
alpha_max T, v >= 0 when reversing is forbidden, the batch engine equals the
readable path to 1e-9, and the robot still never closes below d_stop by its
own motion: the speed limit includes the generated ``stopping_speed``, from
which braking at a_max stands before a person walking towards the robot uses
up the clearance.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples

from interception.simulation import simulation
from interception.simulation import scenarios
from interception.batch import batch
from interception import generated as G
from interception.control.controller import ControllerConfig, InterceptionController
from interception.simulation.scenarios import ROBOT_LIMITS

from test_batch import assert_same_episode, assert_same_metrics, reference

LIMITS = dict(ROBOT_LIMITS, allow_reverse=False)


def _limited(name, seed=0, **changes):
    scenario = scenarios.get(name).replace(seed=seed)
    return scenario, scenario.controller.replace(**LIMITS, **changes)


@pytest.mark.parametrize("name", ["straight", "u-turn", "sine-high"])
def test_commands_within_the_limits(name):
    scenario, config = _limited(name)
    ep = simulation.simulate(scenario, config, sensing=scenario.sensing())
    command = np.vstack([[0.0, 0.0], ep.command])  # the robot starts at rest
    dv, dw = np.abs(np.diff(command, axis=0)).T
    assert dv.max() <= config.a_max * config.T * (1 + 1e-9), dv.max()
    assert dw.max() <= config.alpha_max * config.T * (1 + 1e-9), dw.max()
    assert ep.command[:, 0].min() >= 0.0
    assert ep.metrics["min_distance_robot_moving_m"] >= config.d_stop - 0.05


def test_without_limits_the_command_is_unchanged():
    """With the limits inactive (no limit, reversing allowed) the policy is the unlimited one."""
    c = ControllerConfig()
    free = InterceptionController(c)
    huge = InterceptionController(c.replace(a_max=1e6, alpha_max=1e6))
    for state in ((6.0, 3.0, 0.0, -1.2), (5.0, 1.0, 0.3, 0.0), (-3.0, 2.0, 1.0, 0.5)):
        a, b = free(*state), huge(*state)
        assert a.v == pytest.approx(b.v, abs=1e-12) and a.omega == pytest.approx(b.omega, abs=1e-12)


def test_no_reverse():
    c = ControllerConfig()
    behind = (-4.0, 0.5, 0.0, 0.0)  # the goal behind the robot: eq. (14) reverses
    assert InterceptionController(c)(*behind).v < 0
    assert InterceptionController(c.replace(allow_reverse=False))(*behind).v == 0.0


@pytest.mark.parametrize("name", ["straight", "stop-and-go", "u-turn"])
def test_batch_equals_the_python_path_with_limits(name):
    scenario, config = _limited(name, seed=1)
    tasks = [(scenario, config, False)]
    [got] = batch.run_batch(tasks, rows=True)
    [result] = batch.run(tasks)
    want, failure = reference(scenario, config)
    assert_same_episode(got, want)
    assert_same_metrics(result, want.metrics, failure, want.sensing["tracked_fraction"])


@settings(max_examples=examples(60))
@given(d0=st.floats(1.2, 6.0), c=st.floats(0.0, 1.4), a_max=st.floats(0.3, 3.0), bearing=st.floats(-0.3, 0.3))
def test_braking_within_a_max_stands_outside_d_stop(d0, c, a_max, bearing):
    """A robot at the largest speed the policy allows at d0 (which it may have after a
    sample of the unlimited law), facing a person who walks towards it at c: while it
    drives towards them, the true distance stays above d_stop."""
    config = ControllerConfig(a_max=a_max, alpha_max=2.0, allow_reverse=False, stop_margin=0.0)
    x = d0 - config.d_stop
    v0 = min(config.v_max, config.brake * x, float(G.stopping_speed(x - config.stop_margin, c, config.T, a_max)))
    ctrl = InterceptionController(config)
    ctrl._last = (v0, 0.0)
    pose = np.array([0.0, 0.0, 0.0])
    person = d0 * np.array([np.cos(bearing), np.sin(bearing)])
    velocity = -c * person / d0
    for _ in range(int(10.0 / config.T)):
        xi = [float(o) for o in G.relative_state(*pose, *person, *velocity)]
        cmd = ctrl(*xi)
        distance = float(np.hypot(*(person - pose[:2])))
        if cmd.v * np.cos(cmd.bearing) > 0:
            assert distance >= config.d_stop - 1e-9, (distance, cmd)
        if cmd.v == 0 and cmd.mode == "stop":
            break
        pose = np.array([float(o) for o in G.unicycle_step(*pose, cmd.v, cmd.omega, config.T)])
        person = person + velocity * config.T
        if np.hypot(*(person - pose[:2])) < 0.2:  # the person walked into a standing robot
            break


@pytest.mark.parametrize("name", ["straight", "stationary", "stop-and-go", "u-turn", "sine-high", "circle"])
def test_safety_with_limits_over_seeds(name):
    tasks = [(scenarios.get(name).replace(seed=seed), None, False) for seed in range(6)]
    tasks = [(s, s.controller.replace(**LIMITS), False) for s, _, _ in tasks]
    for r in batch.run(tasks, processes=2):
        moving = r["min_distance_robot_moving_m"]
        assert moving is None or moving >= 1.0 - 0.05, r


def test_bad_limits_are_refused():
    with pytest.raises(ValueError, match="a_max"):
        ControllerConfig(a_max=0.0)
    with pytest.raises(ValueError, match="alpha_max"):
        ControllerConfig(alpha_max=float("nan"))
    with pytest.raises(ValueError, match="allow_reverse"):
        ControllerConfig(allow_reverse="no")


@settings(max_examples=examples(200))
@given(x=st.floats(0.0, 5.0), c=st.floats(0.0, 1.4), a_max=st.floats(0.3, 3.0), share=st.floats(0.0, 1.0))
def test_stopping_speed_stays_feasible_from_sample_to_sample(x, c, a_max, share):
    """The robot's own motion keeps the braking plan feasible: from any v <= v_stop(x, c),
    one sample at v with the person closing at c leaves x' = x - (v + c) T, and the speed
    the rate limit forces next, v - a_max T, is still at most v_stop(x', c) (by a_max T^2 / 2
    of clearance, ``derivations/arrival.py``): braking at a_max never has to outrun the
    stopping speed on the true clearance."""
    T = ControllerConfig().T
    v = share * float(G.stopping_speed(x, c, T, a_max))
    following = x - (v + c) * T
    forced = v - a_max * T
    if forced > 0:
        assert forced <= float(G.stopping_speed(max(following, 0.0), c, T, a_max)) + 1e-12, (v, forced, following)


def _hotel_139(**changes):
    """ETH hotel person 139 with the limits: the closest approach while driving of
    that recording with the camera + EKF (0.953 m with the defaults)."""
    scenario = scenarios.recorded("eth_hotel", 139, seed=139, min_duration=12.0)
    config = scenario.controller.replace(**LIMITS, **changes)
    return scenario, config


def test_hotel_closest_while_driving_is_the_estimate_error_not_the_robots_motion():
    """Where the limited robot comes inside d_stop on a recording, the person stands
    still, with the true state it stays outside, and the shortfall is no more than the
    estimated distance's excess over the true one beyond stop_margin, which braking on
    the estimate cannot see: the margin set to that excess, it stays outside again."""
    scenario, config = _hotel_139()
    exact = simulation.simulate(scenario, config, sensing=scenario.sensing(True))
    assert exact.metrics["min_distance_robot_moving_m"] >= config.d_stop
    ep = simulation.simulate(scenario, config, sensing=scenario.sensing())
    closest = ep.metrics["min_distance_robot_moving_m"]
    closest_at = int(np.argmin(np.where(ep.command[:, 0] * np.cos(ep.bearing) > 0, ep.distance, np.inf)))
    last_4s = slice(max(closest_at - int(4.0 / config.T), 0), closest_at + 1)
    assert np.linalg.norm(ep.person_velocity[last_4s], axis=1).max() < 1e-3  # the person stands: no approach
    stop = int(np.argmax(ep.mode == "stop"))
    excess = np.hypot(ep.estimate[:stop, 0], ep.estimate[:stop, 1]) - ep.distance[:stop]
    shortfall = config.d_stop - closest
    if shortfall > 0:  # 0.047 m: the estimate 0.157 m too long, 0.057 m beyond stop_margin
        assert excess.max() - config.stop_margin >= shortfall, (excess.max(), shortfall)
    wider = simulation.simulate(scenario, config.replace(stop_margin=float(excess.max())), sensing=scenario.sensing())
    assert wider.metrics["min_distance_robot_moving_m"] >= config.d_stop
