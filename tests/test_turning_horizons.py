"""The horizons over a turn (``interception.estimation.turning``) against the same
iterations written out by hand: the gap, its rate bound and the least-lag
criterion typed here as plain casadi expressions, independently of the
generated functions the runtime calls. The runtime keeps only the iteration,
so the two agree to 1e-12 s on drawn scenes, people slower and faster than
the robot, turning and fading; where a scene is ill-conditioned (a meeting
near a double root, a point exactly as fast as the robot) the two forms'
different rounding may move the result further, and there they agree within
what the hand-written iteration itself moves when its inputs move by a few
units in the last place.
"""

import functools
import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st
from conftest import examples

from interception import generated as G
from interception.estimation import turning as tn

AGREE = 1e-12


def _reference_first_meeting(point, v_max, tau_max, L, safe_steps, newton_steps):
    def gap(tau_):
        p1, p2, u1, u2 = point(tau_)
        norm = ca.sqrt(ca.fmax(p1 ** 2 + p2 ** 2, 1e-300))
        return norm - v_max * tau_, (p1 * u1 + p2 * u2) / norm - v_max

    tau = ca.SX(0)
    for k in range(safe_steps + newton_steps):
        g, dg = gap(tau)
        step = ca.fmax(g, 0) / L if k < safe_steps else g / ca.fmax(-dg, L / tn.NEWTON_CAP)
        tau = ca.fmin(ca.fmax(tau + step, 0), tau_max)
    return tau


def _reference_least_lag(point, v_max, tau_max, steps=tn.LAG_STEPS):
    t = ca.SX.sym("t")
    p1, p2, u1, u2 = point(t)
    k = 2 * t * (p1 * u1 + p2 * u2) - p1 ** 2 - p2 ** 2 - (v_max * t) ** 2
    dk = ca.jacobian(k, t)
    lag = (p1 ** 2 + p2 ** 2) / ca.fmax(t, 1e-9) - v_max ** 2 * t
    q1, q2, w1, w2 = point(ca.SX(0))
    a2 = w1 ** 2 + w2 ** 2 - v_max ** 2
    tau = ca.fmin(ca.sqrt((q1 ** 2 + q2 ** 2) / ca.fmax(a2, (q1 ** 2 + q2 ** 2) / tau_max ** 2 + 1e-12)), tau_max)
    for _ in range(steps):
        kk, dd = ca.substitute([k, dk], [t], [tau])
        step = ca.if_else(dd > 0, -kk / ca.fmax(dd, 1e-12), 0)
        tau = ca.fmin(ca.fmax(tau + step, 1e-3 * tau_max), tau_max)
    return tau, ca.substitute(lag, t, tau)


def _reference_goal_time(point, v_max, tau_max, L):
    met_at = _reference_first_meeting(point, v_max, tau_max, L, tn.SAFE_STEPS, tn.NEWTON_STEPS)
    p1, p2, _, _ = point(met_at)
    met = ca.sqrt(p1 ** 2 + p2 ** 2) - v_max * met_at <= tn.MET
    lag_at, lag = _reference_least_lag(point, v_max, tau_max)
    return ca.if_else(ca.logic_or(met, lag <= 0), met_at, lag_at)


ARC_NAMES = ["xi1", "xi2", "vtx_R", "vty_R", "omega_t", "v_max", "tau_max"]
FADE_NAMES = ["xi1", "xi2", "vtx_R", "vty_R", "omega_t", "lambda_turn", "s1", "s2", "v_max", "tau_max"]


@functools.cache
def reference(name):
    """Today's horizon ``name`` of ``turning``, its formulas typed by hand."""
    fade = name.startswith("fade")
    args = [ca.SX.sym(n) for n in (FADE_NAMES if fade else ARC_NAMES)]
    if fade:
        xi1, xi2, v1, v2, w, lam, s1, s2, v_max, tau_max = args
        L = ca.sqrt(v1 ** 2 + v2 ** 2) + ca.fabs(w) * ca.sqrt((s1 - xi1) ** 2 + (s2 - xi2) ** 2) + v_max
        point = lambda tau_: G.fade_predict(xi1, xi2, v1, v2, w, lam, s1, s2, tau_)[:4]  # noqa: E731
    else:
        xi1, xi2, v1, v2, w, v_max, tau_max = args
        L = ca.sqrt(v1 ** 2 + v2 ** 2) + v_max
        point = lambda tau_: G.turn_predict(xi1, xi2, v1, v2, w, tau_)  # noqa: E731
    if name.endswith("time_to_go"):
        tau = _reference_first_meeting(point, v_max, tau_max, L, tn.SAFE_STEPS, tn.NEWTON_STEPS)
    else:
        tau = _reference_goal_time(point, v_max, tau_max, L)
    return ca.Function(name, args, [tau])


HORIZONS = ("arc_time_to_go", "arc_goal_horizon", "fade_time_to_go", "fade_goal_horizon")
coordinate = st.floats(-10, 10)
speed = st.floats(-1.5, 1.5)
turn = st.one_of(st.just(0.0), st.floats(-1.5, 1.5))
offset = st.floats(-1.5, 1.5)
scenes = st.tuples(coordinate, coordinate, speed, speed, turn, st.floats(0, 2), offset, offset,
                   st.floats(0.3, 1.5), st.sampled_from([10.0, 3.0, 20.0]))


#: Units in the last place by which the inputs move in :func:`rounding_spread`.
ULPS = 4


def rounding_spread(f, args):
    """How far f moves when one of its inputs moves by ULPS units in the last place."""
    base, spread = float(f(*args)), 0.0
    for i, a in enumerate(args):
        for direction in (-np.inf, np.inf):
            moved = a
            for _ in range(ULPS):
                moved = np.nextafter(moved, direction)
            spread = max(spread, abs(float(f(*args[:i], moved, *args[i + 1:])) - base))
    return spread


def assert_agree(name, args):
    """Within AGREE, or within how far either search moves when one input moves by ULPS ulps
    (near a double root, or a person as fast as the robot, rounding decides a branch of either)."""
    new, old = getattr(tn, name)(), reference(name)
    got, want = float(new(*args)), float(old(*args))
    if abs(got - want) > AGREE:
        spread = max(rounding_spread(old, args), rounding_spread(new, args))
        assert abs(got - want) <= spread, (name, args, got, want)


def _args(name, scene):
    xi1, xi2, v1, v2, w, lam, d1, d2, v_max, tau_max = scene
    return ((xi1, xi2, v1, v2, w, lam, xi1 + d1, xi2 + d2, v_max, tau_max) if name.startswith("fade")
            else (xi1, xi2, v1, v2, w, v_max, tau_max))


@settings(max_examples=examples(300))
@given(scene=scenes)
@example(scene=(5.4510699094538495, 0.0, 1e-12, 0.3, 0.0, 0.0, 0.0, 0.0, 0.3, 10.0))  # as fast as the robot
def test_the_horizons_are_the_iterations_on_the_hand_written_formulas(scene):
    for name in HORIZONS:
        assert_agree(name, _args(name, scene))


def test_rounding_spread_is_small_where_the_scene_is_well_conditioned():
    """The allowance of ``assert_agree`` is no blanket: on a simple first meeting it is far below 1e-12."""
    args = (6.0, 2.0, 0.3, -0.4, 0.5, 1.0, 10.0)
    assert rounding_spread(reference("arc_time_to_go"), args) < 1e-13


def test_the_horizons_agree_on_many_seeded_scenes():
    """The same on 2000 scenes of a seeded generator, evaluated at once (mapped)."""
    rng = np.random.default_rng(26)
    n = 2000
    xi, v, w = rng.uniform(-10, 10, (2, n)), rng.uniform(-1.5, 1.5, (2, n)), rng.uniform(-1.5, 1.5, n)
    w[::5] = 0.0
    lam, s = rng.uniform(0, 2, n), xi + rng.uniform(-1.5, 1.5, (2, n))
    v_max, tau_max = rng.uniform(0.3, 1.5, n), rng.choice([3.0, 10.0, 20.0], n)
    for name in HORIZONS:
        args = (*xi, *v, w, lam, *s, v_max, tau_max) if name.startswith("fade") else (*xi, *v, w, v_max, tau_max)
        got = np.array(getattr(tn, name)().map(n)(*args)).ravel()
        want = np.array(reference(name).map(n)(*args)).ravel()
        for i in np.flatnonzero(np.abs(got - want) > AGREE):
            assert_agree(name, tuple(float(a[i]) for a in args))


# ---------------------------------------------------------------- the generated pieces of the iterations
person = st.tuples(coordinate, coordinate, speed, speed)


@settings(max_examples=examples(200))
@given(scene=person, v_max=st.floats(0.3, 1.5), tau_max=st.floats(1.0, 30.0))
@example(scene=(0.0, 0.04463604549032141, 0.04463604549032141, 0.5), v_max=0.5, tau_max=1.0)  # a2 at the floor
def test_the_lag_criterion_vanishes_at_the_start_for_a_straight_walker(scene, v_max, tau_max):
    """For a point moving straight (eq. 8), k(sqrt(a0 / a2)) = 0: the start is the least-lag time, and
    it is the least-lag branch of the closed-form goal_horizon where no meeting exists."""
    xi1, xi2, v1, v2 = scene
    start = float(G.least_lag_start(*scene, v_max, tau_max))
    assert 0.0 <= start <= tau_max
    a0, a2 = xi1 ** 2 + xi2 ** 2, v1 ** 2 + v2 ** 2 - v_max ** 2
    floor = a0 / tau_max ** 2 + 1e-12  # the divisor's floor (derivations.turning_horizon.DIVISOR_FLOOR)
    if a0 < 1e-6 or a2 < 1e-3:
        return
    if a2 <= floor:  # the least-lag time at or beyond tau_max: the start is the floor's, at most tau_max
        assert start == pytest.approx(min(math.sqrt(a0 / floor), tau_max), rel=1e-12)
        return
    k, _ = (float(o) for o in G.least_lag_criterion(xi1 + v1 * start, xi2 + v2 * start, v1, v2, v_max, start))
    assert abs(k) <= 1e-12 * (a0 + abs(a2) * start ** 2)
    assert start == pytest.approx(math.sqrt(a0 / a2), rel=1e-12)
    if float(G.time_to_go(*scene, v_max, tau_max)) == tau_max:  # no meeting: the least-lag time
        assert start == pytest.approx(float(G.goal_horizon(*scene, v_max, tau_max)), rel=1e-12)


def _fade_point(scene, w, lam, offset, t):
    xi1, xi2, v1, v2 = scene
    return [float(o) for o in G.fade_predict(*scene, w, lam, xi1 + offset[0], xi2 + offset[1], t)[:4]]


@settings(max_examples=examples(200))
@given(scene=person, w=turn, lam=st.floats(0, 2), offset=st.tuples(offset, offset), v_max=st.floats(0.3, 1.5),
       t=st.floats(0, 20))
def test_the_gap_its_rate_and_the_rate_bound(scene, w, lam, offset, v_max, t):
    """g = |p| - v_max tau and |dg/dtau| <= L on the stand-off point of a fading turn, and on the
    person on the arc (offset 0), where dg/dtau is also checked against a central difference of
    the gap (the arc's position is exact; the fading turn's is a quadrature)."""
    xi1, xi2 = scene[:2]
    s = (xi1 + offset[0], xi2 + offset[1])
    p = _fade_point(scene, w, lam, offset, t)
    g, dg = (float(o) for o in G.turn_gap(*p, v_max, t))
    assert g == pytest.approx(math.hypot(p[0], p[1]) - v_max * t, abs=1e-12 * (1 + abs(g)))
    assert abs(dg) <= float(G.turn_gap_rate_bound(*scene, w, *s, v_max)) * (1 + 1e-12)
    L = float(G.turn_gap_rate_bound(*scene, w, xi1, xi2, v_max))
    arc = [float(o) for o in G.turn_predict(*scene, w, t)]
    dg = float(G.turn_gap(*arc, v_max, t)[1])
    assert abs(dg) <= L * (1 + 1e-12)
    if math.hypot(arc[0], arc[1]) > 0.1:
        h = 1e-6
        ahead, behind = (float(G.turn_gap(*G.turn_predict(*scene, w, t + d), v_max, t + d)[0]) for d in (h, -h))
        assert dg == pytest.approx((ahead - behind) / (2 * h), abs=1e-5 * (1 + L))


@settings(max_examples=examples(200))
@given(scene=person, w=turn, v_max=st.floats(0.3, 1.5), t=st.floats(0.5, 20))
def test_the_lag_criterion_is_the_slope_of_the_lag(scene, w, v_max, t):
    """k = tau^2 d(f / tau)/dtau along an arc, against a central difference of the lag."""
    p = [float(o) for o in G.turn_predict(*scene, w, t)]
    k, _ = (float(o) for o in G.least_lag_criterion(*p, v_max, t))
    h = 1e-5
    ahead, behind = (float(G.least_lag_criterion(*G.turn_predict(*scene, w, t + d), v_max, t + d)[1])
                     for d in (h, -h))
    scale = (p[0] ** 2 + p[1] ** 2) / t + v_max ** 2 * t
    assert k / t ** 2 == pytest.approx((ahead - behind) / (2 * h), abs=1e-5 * (1 + scale))
