"""The predicted goal is a continuous function of the estimate: no leap at the
catchable boundary of the time to go, none at the slow-walker switch, and a
bounded change for a 1 cm / 1 cm/s change of the estimate."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from interception import generated as G
from interception import metrics, scenarios, simulation
from interception.controller import ControllerConfig, InterceptionController


def _goal(ctrl, *estimate):
    """The goal in F_R of one call: at distance e and bearing alpha (consistent labels)."""
    cmd = ctrl(*estimate)
    return cmd.e * np.array([np.cos(cmd.alpha), np.sin(cmd.alpha)])


def _walking(c, speed=1.2):
    return speed * c, speed * np.sqrt(1 - c * c)


def test_horizon_has_no_leap_at_the_catchable_boundary():
    """A walker faster than v_plan, seen from just outside and just inside the
    set where the meeting equation has a root: the horizon was 0.32 s on one
    side and tau_max = 10 s on the other, and the goal moved by 11.6 m."""
    ctrl = InterceptionController(ControllerConfig(goal="person"))
    inside, outside = (ctrl(0.3, 0.0, *_walking(c)) for c in (-0.746, -0.745))
    assert abs(inside.horizon - outside.horizon) < 0.05
    cs = np.linspace(-1.0, 1.0, 20001)
    goals = np.array([_goal(ctrl, 0.3, 0.0, *_walking(c)) for c in cs])
    assert np.max(np.hypot(*np.diff(goals, axis=0).T)) < 0.05  # steps of 1e-4 in cos(heading)


def test_goal_horizon_is_the_meeting_time_where_there_is_one():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        xi = rng.uniform(-8, 8, 2)
        v = rng.uniform(-1.5, 1.5, 2)
        meeting = float(G.time_to_go(*xi, *v, 0.8, 10.0))
        a2 = v @ v - 0.8 ** 2
        has_root = a2 < 0 or (2 * xi @ v < 0 and (2 * xi @ v) ** 2 >= 4 * a2 * (xi @ xi))
        if has_root:
            assert float(G.goal_horizon(*xi, *v, 0.8, 10.0)) == pytest.approx(meeting, rel=1e-12, abs=1e-12)


def test_slow_walker_goal_has_no_leap():
    """At |v_t^R| = v_walk_min the stand-off point swung from the line of sight
    to the walking direction: e = 5.20 m against e = 8.10 m."""
    ctrl = InterceptionController(ControllerConfig())
    below, above = (_goal(ctrl, 5.0, 0.0, v, 0.0) for v in (0.1999, 0.2001))
    assert np.hypot(*(below - above)) < 0.01
    # across the whole blend, in every walking direction: steps of 1e-4 m/s
    speeds = np.linspace(0.0, 0.4, 4001)
    for heading in np.linspace(-np.pi, np.pi, 9):
        goals = np.array([_goal(ctrl, 5.0, 1.0, s * np.cos(heading), s * np.sin(heading)) for s in speeds])
        assert np.max(np.hypot(*np.diff(goals, axis=0).T)) < 0.05


def test_v_walk_min_must_be_positive():
    with pytest.raises(ValueError, match="v_walk_min must be a finite number > 0"):
        ControllerConfig(v_walk_min=0.0)


@pytest.mark.parametrize("walker", ["sine-high", "circle"])
def test_goal_does_not_leap_before_arrival(walker):
    """Perfect sensing: the goal moved 11-12 m in one step when the person
    became uncatchable at v_plan, right before arrival."""
    s = scenarios.get(walker)
    ep = simulation.simulate(s, s.controller, sensing=s.sensing(perfect=True))
    assert ep.arrival_index is not None
    assert metrics.max_goal_step(ep) < 0.5
