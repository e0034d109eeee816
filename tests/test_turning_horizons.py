"""The horizons over a turn (``interception.estimation.turning``) against the same
iterations written out by hand: the gap, its rate bound and the least-lag
criterion typed here as plain casadi expressions, independently of the
generated functions the runtime calls. The runtime keeps only the iteration,
so the two agree to rounding (1e-12 s) on drawn scenes, people slower and
faster than the robot, turning and fading.
"""

import functools

import casadi as ca
import numpy as np
from hypothesis import given, settings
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


def _both(name, scene):
    xi1, xi2, v1, v2, w, lam, d1, d2, v_max, tau_max = scene
    args = ((xi1, xi2, v1, v2, w, lam, xi1 + d1, xi2 + d2, v_max, tau_max) if name.startswith("fade")
            else (xi1, xi2, v1, v2, w, v_max, tau_max))
    return float(getattr(tn, name)()(*args)), float(reference(name)(*args))


@settings(max_examples=examples(300))
@given(scene=scenes)
def test_the_horizons_are_the_iterations_on_the_hand_written_formulas(scene):
    for name in HORIZONS:
        got, want = _both(name, scene)
        assert abs(got - want) <= AGREE, (name, got, want)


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
        assert np.max(np.abs(got - want)) <= AGREE, name
