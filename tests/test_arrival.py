"""Arrival behind a receding person (derivations/arrival.py) and the failure reasons.

* The lag of eq. (14) behind a receding goal, u / (k1 (1 + u)), and the
  trailing gap it leaves with the time-to-go horizon, are identities of the
  derivation; the widened stop band reaches past where a trailing robot settles.
* A person who walks away from the robot more slowly than it can drive is
  reached: beta = 0 at 0.15 m/s (line of sight), beta = pi at 0.4 and 0.6 m/s
  (before, the robot settled at 1.171, 1.195 and 1.200 m, outside the band's
  edge at 1.170 m, for ever); over speeds, start poses and sensing by hypothesis.
* From the side (|beta| = pi/2, 3 pi/4): where eq. (14) keeps pace with a goal
  moving at u (the settling point of the moving-goal error system, derived; its
  bracket against a bisection root; the policy at rest there, inside the band),
  and every person walking at 0.4-0.75 m/s is reached (before, 1.176 m against a
  band's edge at 1.170 m, for ever).
* ``unreachable``: a person faster than the robot who walks away from it.
"""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples

from derivations import arrival
from interception.simulation import metrics
from interception.batch import batch
from interception import generated as G
from interception.cli import main
from interception.control.controller import ControllerConfig, InterceptionController
from interception.simulation.scenarios import Scenario
from interception.simulation.simulation import simulate
from interception.people.walkers import StraightWalker

V_MAX = ControllerConfig().v_max


def _walking_away(beta, speed, start=(5.0, 0.0), heading=0.0, duration=60.0, robot=(0.0, 0.0, 0.0)):
    return Scenario("away", "", robot, StraightWalker(start=start, heading=heading, speed=speed),
                    ControllerConfig(beta=beta), duration=duration)


def test_lag_of_eq14_and_the_trailing_gap():
    assert arrival.lag_identity() == 0
    u, k1 = arrival.u, arrival.k1
    assert arrival.lag.equals(u / (k1 * (1 + u)))
    # the gap behind the stand-off point never exceeds the lag (the goal is ahead of it)
    bound = arrival.gap_bound()
    for values in ({u: 0.3, k1: 1.5, arrival.v_plan: 0.8}, {u: 0.79, k1: 0.2, arrival.v_plan: 0.8}):
        assert float(bound.subs(values)) >= 0
    assert arrival.stopping_speed_identity() == 0


def _widening(xi, vt, s, tau, c):
    """The generated widening of the stop band (as the policy composes it) and the trailing speed."""
    trailing, angle = G.arrival_trailing(*xi, *vt, *s)
    w = G.arrival_widening(trailing, angle, tau, c.k1, c.brake, c.stop_margin, c.e_switch, c.k2, c.d_stop,
                           c.v_plan)
    return float(w), float(trailing)


@pytest.mark.parametrize("u", [0.05, 0.15, 0.4, 0.6, 0.75, 0.9])
def test_band_reaches_past_the_trailing_robot(u):
    """The widened band's edge lies beyond where the trailing robot settles (the
    larger of the lag's and the brake limit's distance), by one sample of travel."""
    c = ControllerConfig()
    tau = 0.3
    settle = c.d_stop + max(c.stop_margin + u / (c.k1 * (1 + u)) - u * tau, u / c.brake)
    # a robot 2 m straight behind the person, its stand-off point on the line between
    xi = (2.0, 0.0)
    w, trailing = _widening(xi, (u, 0.0), (xi[0] - 1.0, 0.0), tau, c)
    assert trailing == pytest.approx(u)
    edge = c.d_stop + c.stop_margin + c.e_switch + c.v_max * c.T + w
    assert edge >= settle + c.v_max * c.T - 1e-12


def test_no_widening_for_a_person_walking_towards_the_robot():
    c = ControllerConfig()
    w, _ = _widening((4.0, 0.0), (-1.2, 0.0), (3.0, 0.0), 0.5, c)
    assert w == 0.0


@pytest.mark.parametrize("beta, speed", [(0.0, 0.15), (np.pi, 0.4), (np.pi, 0.6)])
def test_receding_person_is_reached(beta, speed):
    ep = simulate(_walking_away(beta, speed))
    assert ep.metrics["arrived"], (ep.distance[-1], ep.mode[-1])
    assert ep.metrics["intercepted"]
    assert ep.metrics["min_distance_robot_moving_m"] >= ep.config.d_stop - 0.05


@pytest.mark.parametrize("speed", ["0.4", "0.6"])
def test_cli_from_behind_arrives(capsys, speed):
    assert main(["simulate", "--perfect-sensing", "--beta", "3.14159", "--speed", speed, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["arrived"] is True
    assert "failure_reason" in report
    assert (report["failure_reason"] is None) == report["intercepted"]


def test_cli_summary_names_the_failure(capsys):
    assert main(["simulate", "--perfect-sensing", "--target", "straight", "--speed", "1.2", "--robot-start=-20,-20,0",
                 "--duration", "5"]) == 0
    first = capsys.readouterr().out.splitlines()[0]
    assert "NOT intercepted (" in first


def test_unreachable_person():
    """Faster than the robot, passing it and walking on away from it: within reach
    once (not "out of reach"), but at the end "unreachable" (readable and batch)."""
    scenario = _walking_away(np.pi, 1.3, start=(6.0, 2.0), heading=np.pi, robot=(0.0, -6.0, 0.0), duration=25.0)
    ep = simulate(scenario)
    assert metrics.reachable(ep)
    assert not ep.metrics["arrived"]
    assert metrics.failure(ep) == "unreachable"
    [result] = batch.run([(scenario, scenario.controller, True)])
    assert result["failure"] == "unreachable"
    # the same person walking towards the robot can be caught
    assert metrics.catchable((0.0, 0.0, 0.0), (5.0, 0.0), (-1.2, 0.0), V_MAX, 1.0)


def test_catchable_against_sampling():
    """catchable equals a dense search of |xi + v t| - d_stop - v_max t <= 0 over t in [0, 200] s."""
    rng = np.random.default_rng(1)
    t = np.linspace(0.0, 200.0, 200001)
    for _ in range(200):
        xi, v = rng.uniform(-8, 8, 2), rng.uniform(-1.6, 1.6, 2)
        if abs(np.hypot(*v) - V_MAX) < 0.1:  # so slow to close that 200 s cannot show it
            continue
        sampled = np.any(np.hypot(xi[0] + v[0] * t, xi[1] + v[1] * t) - 1.0 - V_MAX * t <= 1e-9)
        exact = metrics.catchable((0.0, 0.0, 0.0), xi, v, V_MAX, 1.0)
        if exact != sampled:  # only at the boundary, where the closest approach is within sampling
            gap = np.min(np.hypot(xi[0] + v[0] * t, xi[1] + v[1] * t) - 1.0 - V_MAX * t)
            assert abs(gap) < 1e-3, (xi, v, exact, gap)


# ---------------------------------------------------------------- every receding person is reached
#: The people the derivation covers: walking away from a robot arriving from behind them
#: (beta = pi, the arrival direction along their walk) or slower than v_walk_min (line of
#: sight), at up to 0.9 v_max, from start poses 3-8 m behind them within 30 deg of their path.
RECEDING = dict(
    speed=st.floats(0.0, 0.9 * V_MAX),
    beta=st.one_of(st.floats(np.pi - 0.05, np.pi), st.floats(-np.pi, -np.pi + 0.05)),
    distance=st.floats(3.0, 8.0),
    offset=st.floats(-np.pi / 6, np.pi / 6),
    heading=st.floats(-np.pi, np.pi),
    facing=st.floats(-np.pi, np.pi),
)


def _walking(name, speed, beta, distance, bearing, heading, facing):
    """A robot at the origin facing ``facing``, a person ``distance`` away at ``bearing``
    walking straight along ``heading`` at ``speed``; long enough for the robot to catch up."""
    start = distance * np.array([np.cos(bearing), np.sin(bearing)])
    duration = 30.0 + 3.0 * distance / max(V_MAX - speed, 0.1)
    return Scenario(name, "", (0.0, 0.0, facing), StraightWalker(start=tuple(start), heading=heading,
                                                                  speed=max(speed, 1e-6)),
                    ControllerConfig(beta=beta), duration=duration)


def _assert_reached(scenario, perfect, closest):
    """The episode arrives (with the camera, or loses the track: never drives on blind), and the
    robot's own motion never brings it within ``closest`` of the person."""
    [r] = batch.run([(scenario, scenario.controller, perfect)])
    assert r["arrived"] or (not perfect and r["failure"] == "lost track"), r
    assert r["min_distance_robot_moving_m"] is None or r["min_distance_robot_moving_m"] >= closest


def _receding(speed, beta, distance, offset, heading, facing):
    return _walking("away", speed, beta, distance, heading + offset, heading, facing)


@settings(max_examples=examples(20))
@given(**RECEDING)
def test_every_receding_person_is_reached_perfect(speed, beta, distance, offset, heading, facing):
    _assert_reached(_receding(speed, beta, distance, offset, heading, facing), True, 0.95)


@settings(max_examples=examples(10))
@given(**RECEDING, seed=st.integers(0, 1000))
def test_every_receding_person_is_reached_camera(speed, beta, distance, offset, heading, facing, seed):
    _assert_reached(_receding(speed, beta, distance, offset, heading, facing).replace(seed=seed), False, 0.95)


# ---------------------------------------------------------------- arriving from the side
def test_settling_point_of_the_moving_goal_error_system():
    """A robot keeping pace with its goal keeps every error coordinate constant; eq.
    (14)'s omega there is the fixed-point form; behind the person the settling
    point is the lag's (the widening of before)."""
    assert set(arrival.steady_state_identity().values()) == {0}
    assert arrival.steady_omega_identity() == 0
    assert arrival.settling_identity() == (0, 0)


def _settled(u, sigma, k1, k2):
    """alpha and e where eq. (14) keeps pace with a goal moving at u (a root of omega = 0 found by
    bisection, independent of the derivation's bracket), and g."""
    from scipy.optimize import brentq
    g = k1 * (1 + u * np.cos(sigma) ** 2)
    omega = lambda a: k2 * a + g * np.cos(a) * (np.sin(a) + (a - sigma) * np.sinc(a / np.pi))  # eq. (14)
    a = 0.0 if sigma == 0 else brentq(omega, min(0.0, sigma / 2), max(0.0, sigma / 2), xtol=1e-14)
    return a, u / (g * np.cos(a)), g


@pytest.mark.parametrize("k1, k2", [(1.5, 6.0), (0.5, 1.0), (3.0, 0.5)])
def test_settling_bracket_and_distance(k1, k2):
    """The bracket holds the root of omega = 0, and the settling distance bounds the
    distance of the settled robot (from the root), as the widening weighs it by at most
    2 mm more where it counts in full (a person walking away from the arrival side or
    across it), 1 cm towards head-on."""
    import sympy as sp
    sym = (arrival.u, arrival.sigma, arrival.k1, arrival.k2)
    bracket = sp.lambdify(sym, list(arrival.settling_bracket))
    rest = (arrival.tau, arrival.d_standoff, arrival.v_plan)
    bound = sp.lambdify(sym + rest, arrival.settling_distance)
    offset = sp.lambdify(sym + rest + (arrival.tan_alpha,), list(arrival.settling_offset))
    for u in (0.05, 0.4, 0.75, 0.9):
        for sigma in np.linspace(-3.1, 3.1, 25):
            a, e, g = _settled(u, sigma, k1, k2)
            lo, hi = bracket(u, sigma, k1, k2)
            assert min(abs(lo), abs(hi)) - 1e-12 <= abs(a) <= max(abs(lo), abs(hi)) + 1e-12
            assert np.sign(lo) == np.sign(sigma) and abs(hi) < abs(sigma) / 2
            for tau in (0.0, 0.3, 2.0):
                tau_settled = min(tau, e / 0.8)  # the settled robot meets its goal at v_plan
                exact = np.hypot(*offset(u, sigma, k1, k2, tau_settled, 1.1, 0.8, np.tan(a)))
                got = bound(u, sigma, k1, k2, tau, 1.1, 0.8)
                assert got >= exact - 1e-9
                # as the widening weighs it: tight where it counts in full (cos sigma >= 0)
                weight = min(1.0, 1.0 + np.cos(sigma))
                assert weight * (got - exact) <= (2e-3 if np.cos(sigma) >= 0 else 1e-2)


@pytest.mark.parametrize("beta, u", [(np.pi / 2, 0.4), (-np.pi / 2, 0.6), (3 * np.pi / 4, 0.6), (np.pi, 0.4)])
def test_settled_robot_is_at_rest_and_inside_the_band(beta, u):
    """A robot heading along the walk at the settling point (alpha the root of omega = 0,
    e cos(alpha) = u / g, the time-to-go horizon e / v_plan): the policy's own goal is
    there, eq. (14) commands (u, 0), keeping pace, and the stop band reaches it."""
    c = ControllerConfig(beta=beta)
    sigma = np.angle(np.exp(1j * (np.pi + beta)))  # the desired heading from the walking direction
    a, e, _ = _settled(u, sigma, c.k1, c.k2)
    tau = e / c.v_plan
    d = c.d_stop + c.stop_margin
    xi = np.array([e * np.cos(a) - u * tau + d * np.cos(sigma), e * np.sin(a) + d * np.sin(sigma)])
    cmd = InterceptionController(c)(*xi, u, 0.0)
    assert (cmd.e, cmd.alpha, cmd.sigma, cmd.horizon) == pytest.approx((e, a, sigma, tau), abs=1e-9)
    v, omega = (float(o) for o in G.control_law(cmd.e, cmd.alpha, cmd.theta_e, cmd.sigma, cmd.vt_norm, c.k1, c.k2))
    assert (v, omega) == pytest.approx((u, 0.0), abs=1e-9)
    assert cmd.mode == "stop", np.hypot(*xi)


def test_person_walking_across_the_arrival_line_is_reached():
    """Before, the robot settled alongside at 1.176 m, outside the band's edge at 1.170 m, for ever."""
    ep = simulate(Scenario("across", "", (0.0, 0.0, 0.0), StraightWalker(start=(5.0, 2.0), heading=0.0,
                                                                          speed=0.4),
                           ControllerConfig(beta=np.pi / 2), duration=60.0))
    assert ep.metrics["arrived"]
    assert ep.metrics["min_distance_robot_moving_m"] >= ep.config.d_stop


#: Arrivals from the side or from behind the side (|beta| in [pi/2, 3 pi/4], the arrival
#: direction across or along the walk) of people walking at 0.4-0.75 m/s, from start poses 3-8 m away.
SIDE = dict(
    speed=st.floats(0.4, 0.75),
    beta=st.one_of(st.floats(np.pi / 2, 3 * np.pi / 4), st.floats(-3 * np.pi / 4, -np.pi / 2)),
    distance=st.floats(3.0, 8.0),
    bearing=st.floats(-np.pi, np.pi),
    heading=st.floats(-np.pi, np.pi),
    facing=st.floats(-np.pi, np.pi),
)


def _side(speed, beta, distance, bearing, heading, facing):
    return _walking("side", speed, beta, distance, bearing, heading, facing)


@settings(max_examples=examples(15))
@given(**SIDE)
def test_every_person_is_reached_from_the_side_perfect(speed, beta, distance, bearing, heading, facing):
    _assert_reached(_side(speed, beta, distance, bearing, heading, facing), True, 1.0)


@settings(max_examples=examples(8))
@given(**SIDE, seed=st.integers(0, 1000))
def test_every_person_is_reached_from_the_side_camera(speed, beta, distance, bearing, heading, facing, seed):
    _assert_reached(_side(speed, beta, distance, bearing, heading, facing).replace(seed=seed), False, 0.95)
