"""With the continuous horizon (the default) the predicted goal is a continuous
function of the estimate: no leap at the catchable boundary of the time to go,
none at the slow-walker switch, and a bounded change for a 1 cm / 1 cm/s change
of the estimate. The time-to-go horizon still leaps: its tests say so."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from interception import generated as G
from interception.simulation import metrics
from interception.simulation import simulation
from interception.simulation import scenarios
from interception.control.controller import ControllerConfig, InterceptionController
from conftest import examples


def _goal(ctrl, *estimate):
    """The goal in F_R of one call: at distance e and bearing alpha (consistent labels)."""
    cmd = ctrl(*estimate)
    return cmd.e * np.array([np.cos(cmd.alpha), np.sin(cmd.alpha)])


def _walking(c, speed=1.2):
    """The velocity of a walker whose direction has cosine c against the line of sight."""
    return speed * c, speed * np.sqrt(1 - c * c)


def test_horizon_has_no_leap_at_the_catchable_boundary():
    """A walker faster than v_plan, seen from just outside and just inside the
    set where the meeting equation has a root: the horizon was 0.32 s on one
    side and tau_max = 10 s on the other, and the goal moved by 11.6 m."""
    ctrl = InterceptionController(ControllerConfig(goal="person", horizon_mode="continuous"))
    inside, outside = (ctrl(0.3, 0.0, *_walking(c)) for c in (-0.746, -0.745))
    assert abs(inside.horizon - outside.horizon) < 0.05
    # every walking direction, in steps of 1e-4 rad: at most 0.1 m (the leap was 11.6 m)
    headings = np.arange(0.0, np.pi, 1e-4)
    goals = np.array([_goal(ctrl, 0.3, 0.0, 1.2 * np.cos(h), 1.2 * np.sin(h)) for h in headings])
    assert np.max(np.hypot(*np.diff(goals, axis=0).T)) < 0.1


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
    ctrl = InterceptionController(ControllerConfig(horizon_mode="continuous"))
    below, above = (_goal(ctrl, 5.0, 0.0, v, 0.0) for v in (0.1999, 0.2001))
    assert np.hypot(*(below - above)) < 0.01
    # across the whole blend, in every walking direction: steps of 1e-4 m/s
    speeds = np.linspace(0.0, 0.6, 6001)
    for heading in np.linspace(-np.pi, np.pi, 9):
        goals = np.array([_goal(ctrl, 5.0, 1.0, s * np.cos(heading), s * np.sin(heading)) for s in speeds])
        assert np.max(np.hypot(*np.diff(goals, axis=0).T)) < 0.05


def test_v_walk_min_must_be_positive():
    with pytest.raises(ValueError, match="v_walk_min must be a finite number > 0"):
        ControllerConfig(v_walk_min=0.0)


def _goal_steps(ep):
    """Independently of metrics: the goal e (cos alpha, sin alpha) in F_R,
    rotated by theta and moved to the robot, its steps up to the arrival."""
    k = ep.arrival_index + 1
    e, alpha = ep.errors[:k, 0], ep.errors[:k, 1]
    x, y, theta = ep.pose[:k].T
    goal = np.column_stack([x + e * np.cos(theta + alpha), y + e * np.sin(theta + alpha)])
    return np.hypot(*np.diff(goal, axis=0).T)


@pytest.mark.parametrize("walker", ["sine-high", "circle"])
def test_goal_does_not_leap_before_arrival(walker):
    """Perfect sensing: the goal moved 10.9 m (sine-high) and 11.4 m (circle)
    in one step when the person became uncatchable at v_plan, right before
    arrival. It now moves on continuously (largest steps 0.47 m and 0.11 m)."""
    s = scenarios.get(walker)
    ep = simulation.simulate(s, s.controller.replace(horizon_mode="continuous"), sensing=s.sensing(perfect=True))
    assert ep.arrival_index is not None
    steps = _goal_steps(ep)
    assert np.max(steps) < 0.5
    assert metrics.max_goal_step(ep) == pytest.approx(np.max(steps), abs=1e-9)
    # the time-to-go horizon leaps there, by tau_max of the person's walk
    leaping = simulation.simulate(s, s.controller.replace(horizon_mode="time-to-go"), sensing=s.sensing(perfect=True))
    assert metrics.max_goal_step(leaping) > 5.0


#: The largest change of the goal, m, for a change of the estimate of at most
#: 1 cm and 1 cm/s, over the working range (the person 1.17-15 m away, at most
#: 2 m/s): measured, not derived (the sup over 2 10^6 random estimates is 3.7 m,
#: for a person walking at about v_plan, where the horizon is near tau_max and
#: steep; the median is 5 cm, 99.9 % are below 0.45 m) ...
GOAL_STEP_BOUND = 5.0
#: ... and for a person slower than 0.7 m/s (v_plan - 0.1; measured sup 0.65 m).
GOAL_STEP_BOUND_SLOW = 1.0

_CTRL = InterceptionController(ControllerConfig(horizon_mode="continuous"))


@settings(max_examples=300, deadline=None)
@given(r=st.floats(1.17, 15.0), bearing=st.floats(-np.pi, np.pi), speed=st.floats(0.0, 2.0),
       heading=st.floats(-np.pi, np.pi), dx=st.tuples(st.floats(-1, 1), st.floats(-1, 1)),
       dv=st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
def test_a_small_change_of_the_estimate_moves_the_goal_a_bounded_step(r, bearing, speed, heading, dx, dv):
    dx, dv = (0.01 * np.array(d) / max(1.0, np.hypot(*d)) for d in (dx, dv))  # |dx| <= 1 cm, |dv| <= 1 cm/s
    xi, v = r * np.array([np.cos(bearing), np.sin(bearing)]), speed * np.array([np.cos(heading), np.sin(heading)])
    step = np.hypot(*(_goal(_CTRL, *xi, *v) - _goal(_CTRL, *(xi + dx), *(v + dv))))
    slow = max(np.hypot(*v), np.hypot(*(v + dv))) < 0.7
    assert step <= (GOAL_STEP_BOUND_SLOW if slow else GOAL_STEP_BOUND)


def test_simulate_json_reports_the_largest_goal_step(capsys):
    import json

    from interception.cli import main

    assert main(["simulate", "--perfect-sensing", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    s = scenarios.get(scenarios.DEFAULT)
    ep = simulation.simulate(s, s.controller, sensing=s.sensing(perfect=True))
    assert r["max_goal_step_m"] == pytest.approx(np.max(_goal_steps(ep)), abs=1e-9)
    assert 0.0 < r["max_goal_step_m"] < 0.05  # a straight walker, perfect sensing: the goal drifts


# ------------------------------------------------------------- out of reach
def test_reach_weight_is_one_where_the_point_cannot_be_met_and_falls_with_the_speed_needed():
    """The generated reach_weight against an independent computation: the speed
    needed to meet the point, min over tau of |xi + v tau| / tau by a dense scan; 1
    wherever the meeting condition at v_plan has no root, 0 wherever it has one at
    (1 - width) v_plan."""
    rng = np.random.default_rng(3)
    taus = np.geomspace(1e-3, 1e7, 400001)  # far enough for the infimum |v| of a point walking away
    width, v_plan = 0.2, 0.8
    met = unmet = 0
    for _ in range(400):
        xi, v = rng.uniform(-6, 6, 2), rng.uniform(-1.6, 1.6, 2)
        w = float(G.reach_weight(*xi, *v, v_plan, width))
        needed = np.min(np.hypot(xi[0] + v[0] * taus, xi[1] + v[1] * taus) / taus)
        assert w == pytest.approx(np.clip((needed / v_plan - 1) / width + 1, 0, 1), abs=2e-3)

        def meets(speed):  # the meeting condition at that speed has a root
            a2, a1, a0 = v @ v - speed ** 2, 2 * xi @ v, xi @ xi
            return a2 < 0 or (a1 < 0 and a1 ** 2 >= 4 * a2 * a0)
        if not meets(v_plan):
            assert w == 1.0
            unmet += 1
        if meets((1 - width) * v_plan):
            assert w == 0.0
            met += 1
    assert met > 50 and unmet > 50


def test_out_of_reach_heading_does_not_move_the_goal():
    """The out-of-reach weight turns the desired heading only: the goal (e, alpha) is the
    same for every reach_width, and the heading sigma differs where the weight does."""
    # a stand-off point passing the robot at 0.6 m/s: within reach at v_plan (weight 0 with
    # a band of 0.1), not at 0.8 v_plan (weight 0.4 with a band of 1)
    estimate = (0.6, 1.4, -0.58, -0.17)
    a, b = (InterceptionController(ControllerConfig(horizon_mode="continuous", reach_width=r))(*estimate)
            for r in (0.1, 1.0))
    assert (a.e, a.alpha, a.horizon) == pytest.approx((b.e, b.alpha, b.horizon), abs=1e-12)
    assert abs(a.sigma - b.sigma) > 0.3


def test_out_of_reach_weight_counts_near_the_arrival_only():
    """The generated out_of_reach_weight against an independent computation: reach_weight
    in full where the point is within d of the robot, none beyond 2 d, linear between."""
    rng = np.random.default_rng(4)
    between = 0
    for _ in range(2000):
        xi, v, d = rng.uniform(-4, 4, 2), rng.uniform(-1.6, 1.6, 2), rng.uniform(0.3, 2.0)
        reach = float(G.reach_weight(*xi, *v, 0.8, 0.1))
        near = np.clip(2 - np.hypot(*xi) / d, 0, 1)
        assert float(G.out_of_reach_weight(*xi, *v, 0.8, 0.1, d)) == pytest.approx(reach * near, abs=1e-12)
        between += bool(reach > 0 and 0 < near < 1)
    assert between > 50


@pytest.mark.parametrize("omega_t", [0.0, 0.4])
def test_out_of_reach_heading_acts_near_the_arrival_only(omega_t):
    """A person passing across the line of sight at 0.6 m/s (the goal the person, so the point
    is the person): within reach at v_plan, not at 0.2 v_plan (a band of 0.8: weight 0.69).
    1.5 m away (within 2 d, d = 1.1 m) the heading turns towards the goal's line of sight, for
    the turning goal too (it kept eq. 12's heading); 4 m away it is eq. (12)'s whatever
    reach_width. The goal itself does not move."""
    def commands(xi2):
        return [InterceptionController(ControllerConfig(goal="person", reach_width=r))(0.0, xi2, 0.6, 0.0,
                                                                                      omega_t=omega_t)
                for r in (0.1, 0.8)]

    near, far = commands(1.5), commands(4.0)
    for a, b in (near, far):
        assert (a.e, a.alpha, a.horizon) == pytest.approx((b.e, b.alpha, b.horizon), abs=1e-12)
    assert abs(near[0].sigma - near[1].sigma) > 0.3
    assert far[0].sigma == pytest.approx(far[1].sigma, abs=1e-12)


def test_recorded_person_is_not_led_off_by_a_far_out_of_reach_heading():
    """The shipped recorded person walks at 1.25 m/s from 2.0 to 2.8 s, out of reach at v_plan
    while their stand-off point is 4-5 m away, then slows to 0.9 m/s. The line of sight to
    that far goal led the robot off the side it had to arrive from and it arrived 16.1 deg
    off (tolerance 15 deg); near the arrival only, it arrives 6.9 deg off."""
    s = scenarios.get("recorded")
    ep = simulation.simulate(s, s.controller, sensing=s.sensing(perfect=True))
    assert ep.config.horizon_mode == "continuous" and ep.metrics["intercepted"]
    assert abs(ep.metrics["approach_angle_error_deg"]) < 10.0


def test_continuous_horizon_catches_the_circle_walker_with_perfect_sensing():
    """Before the out-of-reach heading the robot turned on the spot at omega_max beside
    the person's path (v 0.15-0.23 m/s, 0.31 m off it) and arrived 15.2 deg off
    (tolerance 15 deg); it now drives onto the goal and arrives 9.3 deg off."""
    s = scenarios.get("circle")
    ep = simulation.simulate(s, s.controller.replace(horizon_mode="continuous"), sensing=s.sensing(perfect=True))
    assert ep.metrics["intercepted"]
    assert abs(ep.metrics["approach_angle_error_deg"]) < 12.0


def test_continuous_horizon_is_no_worse_than_the_time_to_go_on_table_i():
    """Camera + EKF, Table I's 20 seeds, with prediction: success of the continuous
    horizon at least that of the time to go on every walker (measured: 100, 100, 60, 70 %
    against 100, 100, 20, 70 %; circle was 0 % before the out-of-reach heading, sine-high
    40 % before it counted near the arrival only)."""
    from interception.comparison import experiments

    for walker in scenarios.TABLE_I:
        s = scenarios.get(walker)
        wins = {}
        for mode in ("time-to-go", "continuous"):
            tasks = [(s.replace(seed=seed), s.controller.replace(horizon_mode=mode), False) for seed in range(20)]
            wins[mode] = sum(r["intercepted"] for r in experiments.run_tasks(tasks, processes=1, progress=False))
        assert wins["continuous"] >= wins["time-to-go"], (walker, wins)


#: The largest step of the continuous goal between control steps on the Table I walkers with
#: perfect sensing, m (measured 0.01, 0.03, 0.47, 0.11; the time to go leaps by 10.9 and 11.4 m).
MAX_GOAL_STEP_PERFECT = 0.5


@pytest.mark.parametrize("walker", scenarios.TABLE_I)
def test_simulate_json_goal_step_of_the_continuous_horizon_is_bounded(walker, capsys):
    import json

    from interception.cli import main

    assert main(["simulate", "--target", walker, "--horizon", "continuous", "--perfect-sensing", "--json"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert 0.0 < r["max_goal_step_m"] < MAX_GOAL_STEP_PERFECT


@settings(max_examples=examples(300), deadline=None)
@given(r=st.floats(0.05, 2.2), bearing=st.floats(-np.pi, np.pi), speed=st.floats(0.0, 2.0),
       heading=st.floats(-np.pi, np.pi), width=st.floats(0.02, 1.0), v_plan=st.floats(0.3, 1.5),
       dv=st.tuples(st.floats(-1, 1), st.floats(-1, 1)))
def test_out_of_reach_weight_is_lipschitz_in_the_velocity_estimate(r, bearing, speed, heading, width, v_plan, dv):
    """Near the arrival (the point within 2 d of the robot, d = 1.1 m) the weight of the line
    of sight moves with the velocity estimate at most at 1 / (width v_plan) per m/s: the
    speed needed is the point's speed across its line of sight (or its speed), Lipschitz
    with 1. With the band of 2 % of v_plan that the heading had, an estimate 1 cm/s off
    moved the weight by up to 0.6 and the heading by up to 2 rad near the arrival (circle
    walker, IMM and fading turn: omega changed by 1200 rad/s per m/s)."""
    dv = 0.01 * np.array(dv) / max(1.0, np.hypot(*dv))  # |dv| <= 1 cm/s
    s = r * np.array([np.cos(bearing), np.sin(bearing)])
    v = speed * np.array([np.cos(heading), np.sin(heading)])
    a, b = (float(G.out_of_reach_weight(*s, *u, v_plan, width, 1.1)) for u in (v, v + dv))
    assert abs(a - b) <= np.hypot(*dv) / (width * v_plan) * (1 + 1e-9) + 1e-12


@pytest.mark.parametrize("width", [0.0, -0.1, 1.5, float("nan")])
def test_reach_width_outside_its_range_is_refused(width):
    """The band reaches down from v_plan, so it is a fraction of v_plan in (0, 1]."""
    with pytest.raises(ValueError, match=r"reach_width must be a finite number > 0 and <= 1"):
        ControllerConfig(reach_width=width)
