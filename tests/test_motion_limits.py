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


def _approach_with_biased_distance(d0, c, excess, sigma_r, a_max=1.0, seconds=12.0, slower=0.0, sigma_c=0.0,
                                   sigma_pos=None, commands=None):
    """The closest true distance while driving of a limited robot facing a person d0 away,
    who walks straight at it at c (m/s), whose estimated distance is ``excess`` too long
    and whose estimated speed towards the robot is ``slower`` (m/s) too slow, with the
    track's ``sigma_r`` and ``sigma_c`` (and ``sigma_pos``, by default sigma_r) given to the
    controller. The robot starts at the largest speed the policy allows on that estimate
    (which it may have after a sample of the unlimited law): min(v_max, brake x,
    v_stop(x - braking margin, planned closing speed)), x the estimated clearance; at rest
    where d0 is beyond 2 m. ``commands``: a list to append each (v, omega) to."""
    config = ControllerConfig(a_max=a_max, alpha_max=2.0, allow_reverse=False)
    ctrl = InterceptionController(config)
    sigma_pos = sigma_r if sigma_pos is None else sigma_pos
    x = d0 + excess - config.d_stop
    margin = float(G.braking_margin(config.stop_margin, sigma_r, a_max, config.T, config.v_max))
    planned = float(G.planned_closing(c - slower, sigma_c, a_max, config.T, config.v_max))
    v0 = min(config.v_max, config.brake * x, float(G.stopping_speed(max(x - margin, 0.0), planned, config.T, a_max)))
    ctrl._last = (v0 if d0 <= 2.0 else 0.0, 0.0)
    pose, person = np.zeros(3), np.array([d0, 0.0])
    velocity = np.array([-c, 0.0])
    closest = np.inf
    for _ in range(int(seconds / config.T)):
        xi1, xi2, vtx, vty = (float(o) for o in G.relative_state(*pose, *person, *velocity))
        d = np.hypot(xi1, xi2)
        scale = 1.0 + excess / d
        cmd = ctrl(xi1 * scale, xi2 * scale, vtx + slower * xi1 / d, vty + slower * xi2 / d, sigma_pos=sigma_pos,
                   sigma_r=sigma_r, sigma_c=sigma_c)
        if commands is not None:
            commands.append((cmd.v, cmd.omega))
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
    estimate's error inside d_stop; planned less 3 sigma_r (the track's deviation of the
    distance along the line of sight), it does not."""
    excess = 0.157
    unaware, config = _approach_with_biased_distance(1.4, 0.0, excess, sigma_r=0.0)
    assert unaware < config.d_stop - 0.02, unaware  # 0.057 m of error beyond the margin, less what braking spares
    aware, _ = _approach_with_biased_distance(1.4, 0.0, excess, sigma_r=excess / 2.7)
    assert aware >= config.d_stop, aware


@settings(max_examples=examples(40), deadline=None)
@given(d0=st.floats(1.2, 3.0), c=st.floats(0.0, 0.8), share=st.floats(0.0, 1.0),
       sigma_r=st.floats(0.0, 0.1), a_max=st.floats(0.5, 3.0))
def test_the_limited_robot_stands_outside_d_stop_while_the_distance_error_is_within_3_sigma(
        d0, c, share, sigma_r, a_max):
    """With the distance estimated too long by up to 3 sigma_r (the generated
    braking_margin's k), or up to stop_margin, whichever is larger, and the person's
    velocity known, the robot braking at a_max stays outside d_stop on the true distance."""
    config = ControllerConfig(a_max=a_max, alpha_max=2.0, allow_reverse=False)
    excess = share * float(G.braking_margin(config.stop_margin, sigma_r, a_max, config.T, config.v_max))
    closest, _ = _approach_with_biased_distance(d0, c, excess, sigma_r, a_max=a_max)
    assert closest >= config.d_stop - 1e-9, (closest, excess)


@settings(max_examples=examples(200))
@given(x=st.floats(0.0, 5.0), c=st.floats(0.0, 1.4), a_max=st.floats(0.3, 3.0), share=st.floats(0.0, 1.0),
       sigma=st.floats(0.0, 0.3), shrink=st.floats(0.0, 1.0))
def test_the_braking_margins_plan_stays_feasible_from_sample_to_sample(x, c, a_max, share, sigma, shrink):
    """From any v within the stopping speed of the estimated clearance x less the braking
    margin, one sample at v (the person closing at c) leaves x' = x - (v + c) T, and the speed
    the rate limit forces next, v - a_max T, is still within the stopping speed of x' less the
    margin, for a sigma_r that does not grow (the filter's covariance shrinks at a detection)."""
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
    max(stop_margin, 3 sigma): the default controller is the same whatever sigma_r."""
    m = float(G.braking_margin(stop_margin, sigma, a_max, T, v_max))
    want = stop_margin if a_max * T >= v_max else max(stop_margin, 3.0 * sigma)
    assert m == pytest.approx(want, abs=1e-12)


@pytest.mark.parametrize("c", [0.0, 0.6])
def test_without_limits_the_deviations_change_no_command_near_the_person(c):
    """The default (no limits): the speed limit and the stop band are the same for any
    trusted sigma_pos, sigma_r and sigma_c, sample by sample, bit for bit, on an approach
    to a person 3 m away, standing or walking towards the robot."""
    runs = []
    for sigma_r, sigma_c in ((0.0, 0.0), (0.2, 0.0), (0.0, 0.5), (0.2, 0.5)):
        commands = []
        closest, _ = _approach_with_biased_distance(3.0, c, 0.0, sigma_r, a_max=np.inf, sigma_c=sigma_c,
                                                    commands=commands)
        runs.append((closest, commands))
    assert all(run == runs[0] for run in runs[1:])
    assert len(runs[0][1]) > 10


def test_zara01_person_34_stays_outside_d_stop_with_the_closing_speeds_allowance():
    """UCY zara01 person 34 with the limits and the camera + EKF: the one recorded person
    the limited robot came inside d_stop of while moving (0.927 m; 0.892 m with braking
    planned on stop_margin alone), before the goal was led round the person. With the true
    state it stayed outside; the estimated distance stayed within the braking margin while
    the robot closed, so what the plan missed was the person's speed towards the robot:
    they turn into its path (0.63 m/s towards it) while the estimate still had them
    crossing (under 0.28 m/s). Since the goal is led round the person the episode keeps
    1.047 m; with the braking plan also made for the estimated closing speed plus 2.2
    sigma_c (generated ``planned_closing``), 1.121 m."""
    scenario = scenarios.recorded("ucy_zara01", 34, seed=34, min_duration=12.0)
    config = scenario.controller.replace(**LIMITS)
    exact = simulation.simulate(scenario, config, sensing=scenario.sensing(True))
    assert exact.metrics["min_distance_robot_moving_m"] >= config.d_stop
    ep = simulation.simulate(scenario, config, sensing=scenario.sensing())
    assert ep.metrics["min_distance_robot_moving_m"] >= config.d_stop, ep.metrics["min_distance_robot_moving_m"]


def test_a_closing_speed_too_slow_beyond_the_allowance_brings_the_limited_robot_inside_d_stop():
    """The mechanism of zara01 person 34's incursion: a person walking at the robot at
    0.63 m/s whose estimated speed towards it is 0.35 m/s too slow. Braking planned on the
    estimate alone (sigma_c = 0) comes inside d_stop; planned on the estimate plus 2.2
    sigma_c (the error 2.1 sigma_c), it does not."""
    unaware, config = _approach_with_biased_distance(2.0, 0.63, 0.0, 0.0, slower=0.35, sigma_c=0.0)
    assert unaware < config.d_stop - 0.1, unaware
    aware, _ = _approach_with_biased_distance(2.0, 0.63, 0.0, 0.0, slower=0.35, sigma_c=0.35 / 2.1)
    assert aware >= config.d_stop, aware


@settings(max_examples=examples(40), deadline=None)
@given(d0=st.floats(1.2, 3.0), c=st.floats(0.0, 0.8), share=st.floats(0.0, 1.0), sigma_c=st.floats(0.0, 0.3),
       a_max=st.floats(0.5, 3.0))
def test_the_limited_robot_stands_outside_d_stop_while_the_closing_speed_error_is_within_3_sigma(
        d0, c, share, sigma_c, a_max):
    """With the person's speed towards the robot estimated too slow by up to 2.2 sigma_c (the
    generated planned_closing's k_c) and the distance known, the robot braking at a_max
    stays outside d_stop on the true distance."""
    slower = share * 2.2 * sigma_c
    closest, config = _approach_with_biased_distance(d0, c, 0.0, 0.0, a_max=a_max, slower=slower, sigma_c=sigma_c)
    assert closest >= config.d_stop - 1e-9, (closest, slower)


def _line_of_sight(z):
    """(|xi|, -(xi . v) / |xi|) of z = [vtx_R, vty_R, xi1, xi2]."""
    r = np.hypot(z[2], z[3])
    return np.array([r, -(z[2] * z[0] + z[3] * z[1]) / r])


@settings(max_examples=examples(200), deadline=None)
@given(xi=st.tuples(st.floats(-8, 8), st.floats(-8, 8)).filter(lambda q: np.hypot(*q) > 0.3),
       v=st.tuples(st.floats(-2, 2), st.floats(-2, 2)),
       A=st.lists(st.floats(-0.5, 0.5), min_size=16, max_size=16))
def test_line_of_sight_deviation_is_the_first_order_spread_by_finite_differences(xi, v, A):
    """The generated line_of_sight_deviation against an independent computation: the
    gradients of the distance and of the closing speed by central differences, J P J^T
    with P = A A^T (any covariance), and sigma_r <= sigma_pos (the bound it replaces)."""
    z = np.array([v[0], v[1], xi[0], xi[1]])
    A = np.reshape(A, (4, 4))
    P = A @ A.T
    h = 1e-6
    J = np.column_stack([(_line_of_sight(z + h * e) - _line_of_sight(z - h * e)) / (2 * h) for e in np.eye(4)])
    want = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", J, P, J), 0.0))
    from interception.estimation import ekf_step
    got = np.array([float(o) for o in ekf_step.line_of_sight_deviation(z, P)])
    scale = np.sqrt(np.abs(J) @ np.abs(P) @ np.abs(J).T).diagonal()
    assert np.all(np.abs(got - want) <= 1e-6 * (1 + scale)), (got, want)
    sigma_pos = float(G.position_deviation(P[2, 2], P[2, 3], P[3, 3]))
    assert got[0] <= sigma_pos * (1 + 1e-12) + 1e-15


def test_line_of_sight_deviation_is_the_spread_of_the_sampled_estimates():
    """A Monte-Carlo of the estimate's error: the standard deviations of the distance and
    of the closing speed over 200 000 states drawn from N(z, P), against the generated
    ones, for a covariance small against the distance (where first order holds)."""
    rng = np.random.default_rng(3)
    z = np.array([-0.4, 0.9, 2.5, 1.2])
    A = rng.normal(0.0, 0.04, (4, 4))
    P = A @ A.T
    samples = rng.multivariate_normal(z, P, 200_000)
    spread = np.std(_line_of_sight(samples.T), axis=1)
    from interception.estimation import ekf_step
    got = np.array([float(o) for o in ekf_step.line_of_sight_deviation(z, P)])
    np.testing.assert_allclose(got, spread, rtol=0.03)
