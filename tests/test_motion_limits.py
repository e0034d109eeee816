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
    that recording with the camera + EKF (0.953 m before the goal was led round the person,
    braking on stop_margin alone; 1.152 m with the braking margin)."""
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


def _approach_with_biased_distance(d0, c, excess, sigma_pos, a_max=1.0, seconds=12.0):
    """The closest true distance while driving of a limited robot facing a person d0 away,
    who walks straight at it at c (m/s, known exactly), and whose estimated distance is
    ``excess`` too long, with the track's ``sigma_pos`` given to the controller. The robot
    starts at the largest speed the policy allows on that estimate (which it may have after
    a sample of the unlimited law): min(v_max, brake x, v_stop(x - braking margin, c)), x
    the estimated clearance; at rest where d0 is beyond 2 m."""
    config = ControllerConfig(a_max=a_max, alpha_max=2.0, allow_reverse=False)
    ctrl = InterceptionController(config)
    x = d0 + excess - config.d_stop
    margin = float(G.braking_margin(config.stop_margin, sigma_pos, a_max, config.T, config.v_max))
    v0 = min(config.v_max, config.brake * x, float(G.stopping_speed(max(x - margin, 0.0), c, config.T, a_max)))
    ctrl._last = (v0 if d0 <= 2.0 else 0.0, 0.0)
    pose, person = np.zeros(3), np.array([d0, 0.0])
    velocity = np.array([-c, 0.0])
    closest = np.inf
    for _ in range(int(seconds / config.T)):
        xi1, xi2, vtx, vty = (float(o) for o in G.relative_state(*pose, *person, *velocity))
        scale = 1.0 + excess / np.hypot(xi1, xi2)
        cmd = ctrl(xi1 * scale, xi2 * scale, vtx, vty, sigma_pos=sigma_pos)
        if cmd.v * np.cos(cmd.bearing) > 0:
            closest = min(closest, float(np.hypot(*(person - pose[:2]))))
        if cmd.v == 0 and cmd.mode == "stop":
            break
        pose = np.array([float(o) for o in G.unicycle_step(*pose, cmd.v, cmd.omega, config.T)])
        person = person + velocity * config.T
        if np.hypot(*(person - pose[:2])) < 0.2:  # the person walked into a standing robot
            break
    return closest, config


def test_a_distance_too_long_beyond_stop_margin_brings_the_limited_robot_inside_d_stop():
    """The mechanism of the recorded incursions with the limits (ETH hotel person 139,
    0.953 m before the goal was led round: the estimate 0.157 m too long, 2.7 sigma_pos):
    braking planned on a clearance less only stop_margin (0.1 m) spends the rest of the
    estimate's error inside d_stop; planned less 3 sigma_pos (the track's), it does not."""
    excess = 0.157
    unaware, config = _approach_with_biased_distance(1.4, 0.0, excess, sigma_pos=0.0)
    assert unaware < config.d_stop - 0.02, unaware  # 0.057 m of error beyond the margin, less what braking spares
    aware, _ = _approach_with_biased_distance(1.4, 0.0, excess, sigma_pos=excess / 2.7)
    assert aware >= config.d_stop, aware


@settings(max_examples=examples(40), deadline=None)
@given(d0=st.floats(1.2, 3.0), c=st.floats(0.0, 0.8), share=st.floats(0.0, 1.0),
       sigma_pos=st.floats(0.0, 0.1), a_max=st.floats(0.5, 3.0))
def test_the_limited_robot_stands_outside_d_stop_while_the_distance_error_is_within_3_sigma(
        d0, c, share, sigma_pos, a_max):
    """With the distance estimated too long by up to 3 sigma_pos (the generated
    braking_margin's k), or up to stop_margin, whichever is larger, and the person's
    velocity known, the robot braking at a_max stays outside d_stop on the true distance."""
    config = ControllerConfig(a_max=a_max, alpha_max=2.0, allow_reverse=False)
    excess = share * float(G.braking_margin(config.stop_margin, sigma_pos, a_max, config.T, config.v_max))
    closest, _ = _approach_with_biased_distance(d0, c, excess, sigma_pos, a_max=a_max)
    assert closest >= config.d_stop - 1e-9, (closest, excess)


@settings(max_examples=examples(200))
@given(x=st.floats(0.0, 5.0), c=st.floats(0.0, 1.4), a_max=st.floats(0.3, 3.0), share=st.floats(0.0, 1.0),
       sigma=st.floats(0.0, 0.3), shrink=st.floats(0.0, 1.0))
def test_the_braking_margins_plan_stays_feasible_from_sample_to_sample(x, c, a_max, share, sigma, shrink):
    """From any v within the stopping speed of the estimated clearance x less the braking
    margin, one sample at v (the person closing at c) leaves x' = x - (v + c) T, and the speed
    the rate limit forces next, v - a_max T, is still within the stopping speed of x' less the
    margin, for a sigma_pos that does not grow (the filter's covariance shrinks at a detection)."""
    config = ControllerConfig(a_max=a_max)
    T, m = config.T, float(G.braking_margin(config.stop_margin, sigma, a_max, config.T, config.v_max))
    later = float(G.braking_margin(config.stop_margin, shrink * sigma, a_max, config.T, config.v_max))
    assert config.stop_margin <= later <= m
    v = share * float(G.stopping_speed(max(x - m, 0.0), c, T, a_max))
    forced = v - a_max * T
    if forced > 0:
        following = x - (v + c) * T
        assert forced <= float(G.stopping_speed(max(following - later, 0.0), c, T, a_max)) + 1e-12


@settings(max_examples=examples(100))
@given(stop_margin=st.floats(0.0, 0.5), sigma=st.floats(0.0, 1.0), a_max=st.floats(0.1, 1e9),
       T=st.floats(0.005, 0.2), v_max=st.floats(0.1, 3.0))
def test_the_braking_margin_is_stop_margin_where_the_robot_halts_within_a_sample(stop_margin, sigma, a_max, T,
                                                                                   v_max):
    """stop_margin where a_max T >= v_max (no limit: the default's NO_LIMIT among them), else
    max(stop_margin, 3 sigma): the default controller is the same whatever sigma_pos."""
    m = float(G.braking_margin(stop_margin, sigma, a_max, T, v_max))
    want = stop_margin if a_max * T >= v_max else max(stop_margin, 3.0 * sigma)
    assert m == pytest.approx(want, abs=1e-12)


def test_without_limits_sigma_pos_changes_no_command_near_the_person():
    """The default (no limits): the speed limit and the stop band are the same for any
    trusted sigma_pos, sample by sample on an approach to a person standing 3 m away."""
    commands = []
    for sigma_pos in (0.0, 0.2):
        closest, _ = _approach_with_biased_distance(3.0, 0.0, 0.0, sigma_pos, a_max=np.inf)
        commands.append(closest)
    assert commands[0] == commands[1]


def test_zara01_person_34_inside_d_stop_is_the_closing_speed_estimate_not_the_distance():
    """UCY zara01 person 34 with the limits and the camera + EKF: the one recorded person
    the limited robot still comes inside d_stop of (0.927 m; 0.892 m with braking planned
    on stop_margin alone). With the true state it stays outside; the estimated distance
    stays within the braking margin while the robot closes, so what the plan misses is the
    person's speed towards the robot: they turn into its path (0.6 m/s towards it) while
    the estimate still has them crossing (under 0.3 m/s)."""
    scenario = scenarios.recorded("ucy_zara01", 34, seed=34, min_duration=12.0)
    config = scenario.controller.replace(**LIMITS)
    exact = simulation.simulate(scenario, config, sensing=scenario.sensing(True))
    assert exact.metrics["min_distance_robot_moving_m"] >= config.d_stop
    ep = simulation.simulate(scenario, config, sensing=scenario.sensing())
    closest = ep.metrics["min_distance_robot_moving_m"]
    if closest >= config.d_stop:
        return
    stop = int(np.argmax(ep.mode == "stop"))
    estimated = np.hypot(ep.estimate[:stop, 0], ep.estimate[:stop, 1])
    sigma = ep.track[:stop, 2]
    near = ep.distance[:stop] < 3.0
    margin = np.array([float(G.braking_margin(config.stop_margin, s, config.a_max, config.T, config.v_max))
                       for s in sigma[near]])
    assert np.all(estimated[near] - ep.distance[:stop][near] <= margin)
    rel = ep.person[:stop] - ep.pose[:stop, :2]
    towards = -np.sum(ep.person_velocity[:stop] * rel, axis=1) / np.hypot(*rel.T)
    towards_estimated = np.maximum(-np.sum(ep.estimate[:stop, :2] * ep.estimate[:stop, 2:], axis=1) / estimated, 0)
    last = slice(stop - int(0.5 / config.T), stop)
    assert (towards[last] - towards_estimated[last]).max() > 0.3, (towards[last], towards_estimated[last])
