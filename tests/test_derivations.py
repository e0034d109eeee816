"""Symbolic identities of the derivation: each check is sympy algebra that
fails if the derived formula, or the paper's printed one it is compared
with, were different.

The paper's printed forms live in derivations/ (``paper_*``) where the code
uses them; the few printed lines no code needs (eq. 5, eq. 17, the third line
of eq. 18) are typed here, next to the check that compares them.
"""

import math

import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples

from derivations import approach, control as ctl, error_system as es, kinematics as kin
from derivations import lyapunov as lyap, prediction as pred
from derivations.error_system import omega_star, u1, u2
from derivations.symbols import (
    alpha, beta, dt, e, k1, k2, lam, omega, omega_max, sigma, tau, theta, theta_e,
    unsinc, v, v_max, v_tx, v_ty, vR1, vR2, vt_norm, x, x_t, xi1, xi2, y, y_t,
)
from interception import generated as G


def is_zero(expr):
    """True when sympy proves ``expr`` (a scalar or a Matrix) identically zero."""
    if isinstance(expr, sp.MatrixBase):
        return all(is_zero(q) for q in expr)
    return sp.simplify(sp.expand_trig(sp.expand(expr))) == 0


# ------------------------------------------------------------- eqs. (2)-(7)
def test_eq3_solves_eq2():
    assert is_zero(kin.relative_position - kin.paper_relative_position)
    # And it does solve eq. (2): putting it back gives the target.
    back = kin.frame_change.subs({xi1: kin.relative_position[0], xi2: kin.relative_position[1]})
    assert is_zero(back - kin.target_position)


def test_eq5_as_printed():
    printed = sp.Matrix([v_tx * sp.cos(theta) + v_ty * sp.sin(theta), -v_tx * sp.sin(theta) + v_ty * sp.cos(theta)])
    assert is_zero(kin.relative_velocity - printed)


def test_eq4_with_xi_from_eq2():
    # The derived rate is in world positions; the printed (4) uses xi. Put the
    # target's world position of eq. (2) into the derived one.
    on_xi = kin.relative_position_rate_world.subs(
        {x_t: kin.frame_change[0], y_t: kin.frame_change[1]}, simultaneous=True)
    assert is_zero(on_xi - kin.paper_relative_position_rate_world)


def test_eq6():
    assert is_zero(kin.relative_position_rate - kin.paper_relative_position_rate)
    # The printed (4) rewritten by the printed (5) gives the printed (6) too.
    assert is_zero(kin._in_robot_frame(kin.paper_relative_position_rate_world) - kin.paper_relative_position_rate)


def test_relative_velocity_rate():
    assert is_zero(kin.relative_velocity_rate - sp.Matrix([omega * vR2, -omega * vR1]))
    # Independently of kinematics._time_derivative: d/dt R(theta)^T v_t with
    # theta' = omega is omega dR^T/dtheta v_t.
    direct = omega * sp.diff(kin.rotation(theta).T, theta) * kin.target_velocity
    assert is_zero(kin._in_robot_frame(direct) - sp.Matrix([omega * vR2, -omega * vR1]))


def test_eq7_rows():
    assert kin.estimator_state == sp.Matrix([vR1, vR2, xi1, xi2])
    assert is_zero(kin.relative_dynamics[2:, 0] - kin.paper_relative_position_rate)


# ------------------------------------------------------- exact unicycle step
STRAIGHT = sp.Matrix([x + v * dt * sp.cos(theta), y + v * dt * sp.sin(theta), theta])


def test_unicycle_step_equals_integrated_flow():
    w = sp.Symbol("w", real=True, nonzero=True)
    assert not kin.unicycle_flow.has(sp.Piecewise)
    assert is_zero((unsinc(kin.unicycle_step) - kin.unicycle_flow).subs(omega, w))


def test_unicycle_step_solves_eq9():
    step = unsinc(kin.unicycle_step)
    rate = kin.unicycle.subs(theta, theta + omega * dt)
    assert is_zero(sp.diff(step, dt) - rate)
    assert is_zero(sp.Matrix([sp.limit(q, dt, 0) for q in step]) - kin.pose)


def test_unicycle_step_at_zero_omega():
    limits = sp.Matrix([sp.limit(unsinc(q), omega, 0) for q in kin.unicycle_step])
    assert is_zero(limits - STRAIGHT)
    assert is_zero(sp.Matrix([sp.limit(q, omega, 0) for q in kin.unicycle_flow]) - STRAIGHT)
    at_zero = kin.unicycle_step.subs(omega, 0)
    assert not at_zero.has(sp.nan, sp.zoo, sp.oo, -sp.oo)
    assert is_zero(at_zero - STRAIGHT)
    # What the sinc form avoids: the integrated flow is 0/0 there.
    assert kin.unicycle_flow.subs(omega, 0).has(sp.nan, sp.zoo)


# ----------------------------------------------------------------- eq. (8)
def test_eq8_prediction():
    assert is_zero(pred.predicted_target - (kin.xi + kin.vR * tau))
    robot_motion = tau * (-sp.Matrix([v, 0]) + omega * sp.Matrix([xi2, -xi1]))
    assert is_zero(pred.paper_predicted_target - pred.predicted_target - robot_motion)
    assert not is_zero(robot_motion)


# ------------------------------------------------------------- eq. (10)-(13)
def test_fixed_goal_rates_are_eq13():
    for k in ("e", "alpha", "theta_e"):
        assert sp.simplify(es.fixed_goal_rates[k] - es.paper_open_loop[k]) == 0, k
    assert es.fixed_goal_rates["sigma"] == -omega


def test_moving_goal_extras():
    documented = {
        "e": u1 * sp.cos(alpha) + u2 * sp.sin(alpha),
        "alpha": (u2 * sp.cos(alpha) - u1 * sp.sin(alpha)) / e,
        "theta_e": (u2 * sp.cos(alpha) - u1 * sp.sin(alpha)) / e - omega_star,
        "sigma": omega_star,
    }
    assert set(es.moving_goal_extra) == set(documented)
    for k, form in documented.items():
        assert sp.simplify(es.moving_goal_extra[k] - form) == 0, k
    # The extra V_dot is e e_dot + alpha alpha_dot + theta_e theta_e_dot of them.
    extra_V = sum(s * documented[k] for s, k in ((e, "e"), (alpha, "alpha"), (theta_e, "theta_e")))
    assert sp.simplify(lyap.moving_goal_extra - extra_V) == 0


# ------------------------------------------------------------ eq. (14)-(15)
def test_sinc_law_is_eq14():
    for k in ("v", "omega"):
        assert sp.simplify(unsinc(ctl.law[k]) - ctl.paper_law[k]) == 0, k
    assert not ctl.law["omega"].subs(alpha, 0).has(sp.nan, sp.zoo)


def test_closed_loop_is_eq15():
    for k in ("e", "alpha", "theta_e"):
        assert sp.simplify(unsinc(ctl.closed_loop_rates[k]) - ctl.paper_closed_loop[k]) == 0, k
    # The printed (13) closed by the printed (14) gives the printed (15).
    printed = ctl.closed_loop(es.paper_open_loop, ctl.paper_law)
    for k in ("e", "alpha", "theta_e"):
        assert sp.simplify(printed[k] - ctl.paper_closed_loop[k]) == 0, k


# ------------------------------------------------------------ eq. (17)-(18)
PRINTED_V = e ** 2 / 2 + alpha ** 2 / 2 + theta_e ** 2 / 2
PRINTED_V_DOT = (-k1 * e ** 2 * sp.cos(alpha) ** 2 - k1 * vt_norm * e ** 2 * sp.cos(sigma) ** 2 * sp.cos(alpha) ** 2
                 - k2 * alpha ** 2)


def _V_dot(rates):
    """V_dot by the chain rule on eq. (17), independent of lyapunov.derivative_along."""
    return sum(sp.diff(PRINTED_V, s) * rates[k] for s, k in ((e, "e"), (alpha, "alpha"), (theta_e, "theta_e")))


def test_V_dot_open_loop_is_eq18():
    assert sp.simplify(lyap.V - PRINTED_V) == 0
    assert sp.simplify(lyap.V_dot_open_loop - lyap.paper_V_dot_open_loop) == 0
    assert sp.simplify(_V_dot(es.paper_open_loop) - lyap.paper_V_dot_open_loop) == 0


def test_closed_loop_identity():
    assert lyap.closed_loop_identity == 0
    assert sp.simplify(lyap.V_dot_claimed - PRINTED_V_DOT) == 0
    assert sp.simplify(unsinc(_V_dot(ctl.closed_loop_rates)) - PRINTED_V_DOT) == 0
    assert sp.expand(-lyap.V_dot_claimed).is_nonnegative


def test_V_dot_semidefinite():
    on_set = lyap.V_dot_claimed.subs({e: 0, alpha: 0})
    assert on_set == 0 and lyap.V_dot_on_invariant_candidate == 0
    assert on_set.free_symbols == set()  # zero for every theta_e, not only theta_e = 0
    witness = {e: 0, alpha: 0, theta_e: sp.Rational(1, 2), sigma: 1, vt_norm: 1, k1: 1, k2: 1}
    assert lyap.V.subs(witness) > 0
    assert lyap.V_dot_claimed.subs(witness) == 0


def test_lasalle_step():
    expected = -k1 * (1 + vt_norm * sp.cos(sigma) ** 2) * theta_e
    assert sp.simplify(lyap.alpha_rate_on_set - expected) == 0
    recomputed = sp.limit(unsinc(ctl.closed_loop_rates["alpha"]).subs(e, 0), alpha, 0)
    assert sp.simplify(recomputed - expected) == 0
    assert ctl.gain.is_positive
    assert sp.expand(ctl.gain - k1).is_nonnegative  # the gain is at least k1


# ---------------------------------------------------------------- saturation
def test_saturation_identity():
    assert lyap.saturation_identity == 0
    scaled = lyap.V_dot_open_loop.subs({v: lam * v, omega: lam * omega}, simultaneous=True)
    assert sp.expand(scaled - lam * lyap.V_dot_open_loop) == 0


_a, _b, _q, _s = sp.symbols("a b q s", nonnegative=True)
_ABS_V, _ABS_W = ctl.saturation_cases()[0][2:]
#: Each case's condition, written as a parametrisation of its region by
#: nonnegative a, b, q, s: e.g. "max is |v|/v_max" means |v|/v_max = 1 + q >= 1
#: and |omega|/omega_max = (1 + q)(1 - s) <= |v|/v_max.
_REGIONS = {
    "max is 1": {_ABS_V: v_max * (1 - _a), _ABS_W: omega_max * (1 - _b)},
    "max is |v|/v_max": {_ABS_V: v_max * (1 + _q), _ABS_W: omega_max * (1 + _q) * (1 - _s)},
    "max is |omega|/omega_max": {_ABS_W: omega_max * (1 + _q), _ABS_V: v_max * (1 + _q) * (1 - _s)},
}


def _nonnegative(expr):
    return sp.factor(sp.simplify(expr)).is_nonnegative is True


@pytest.mark.parametrize("case", ctl.saturation_cases(), ids=lambda c: c[0])
def test_saturation_case_bounds(case):
    name, factor, scaled_v, scaled_w = case
    region = _REGIONS[name]
    # The case's entries are lambda |v| and lambda |omega|.
    assert sp.simplify(scaled_v - factor * _ABS_V) == 0
    assert sp.simplify(scaled_w - factor * _ABS_W) == 0
    # In its region the case's lambda is the saturation factor: 1 / (the chosen
    # argument of the max), and that argument is >= every other.
    arguments = sp.denom(ctl.saturation_factor).args
    ratios = [a.subs({sp.Abs(v): _ABS_V, sp.Abs(omega): _ABS_W}).subs(region) for a in arguments]
    chosen = sp.simplify((1 / factor).subs(region))
    assert any(sp.simplify(r - chosen) == 0 for r in ratios)
    assert all(_nonnegative(chosen - r) for r in ratios)
    # The bounds follow from the region's inequalities.
    lam_v, lam_w, lam_ = (sp.simplify(q.subs(region)) for q in (scaled_v, scaled_w, factor))
    assert _nonnegative(v_max - lam_v)
    assert _nonnegative(omega_max - lam_w)
    assert lam_.is_positive
    assert _nonnegative(1 - lam_)


SIGNED = st.one_of(st.sampled_from([0.0, -0.0, 1e-300, -1e-9, 1.0, -1.0]), st.floats(-10, 10))
LIMIT = st.one_of(st.sampled_from([1e-3, 1.0]), st.floats(1e-3, 5))
EPS = 2.0 ** -52


@settings(max_examples=examples(200))
@given(SIGNED, SIGNED, LIMIT, LIMIT)
def test_generated_saturate(v_, w_, vmax, wmax):
    vs, ws, lam_ = (float(q) for q in G.saturate(v_, w_, vmax, wmax))
    assert 0 < lam_ <= 1
    # v / (|v| / v_max) may round to v_max (1 + a few ulp), not more.
    assert abs(vs) <= vmax * (1 + 4 * EPS) and abs(ws) <= wmax * (1 + 4 * EPS)
    # Direction: the same factor on both, signs kept.
    assert vs == pytest.approx(lam_ * v_, rel=4 * EPS, abs=0) and ws == pytest.approx(lam_ * w_, rel=4 * EPS, abs=0)
    assert math.copysign(1, vs) == math.copysign(1, v_) or v_ == 0
    assert math.copysign(1, ws) == math.copysign(1, w_) or w_ == 0
    if abs(v_) <= vmax and abs(w_) <= wmax:
        assert lam_ == 1 and vs == v_ and ws == w_
    else:
        assert max(abs(vs) / vmax, abs(ws) / wmax) == pytest.approx(1, rel=4 * EPS)


ANGLE = st.one_of(st.sampled_from([0.0, 1e-9, -1e-9, math.pi, -math.pi]), st.floats(-math.pi, math.pi))


@settings(max_examples=examples(200))
@given(st.floats(1e-3, 20), ANGLE, ANGLE, ANGLE, st.floats(0, 3), st.floats(0.05, 5), st.floats(0.05, 5),
       st.floats(0.05, 2), st.floats(0.05, 3))
def test_saturated_law_keeps_V_dot_nonpositive(e_, a_, th_, s_, vt_, k1_, k2_, vmax, wmax):
    v_, w_ = (float(q) for q in G.control_law(e_, a_, th_, s_, vt_, k1_, k2_))
    vs, ws, lam_ = (float(q) for q in G.saturate(v_, w_, vmax, wmax))
    _, V_dot = (float(q) for q in G.lyapunov(e_, a_, th_, v_, w_))
    _, V_dot_sat = (float(q) for q in G.lyapunov(e_, a_, th_, vs, ws))
    _, V_dot_exact = (float(q) for q in G.lyapunov_closed_loop(e_, a_, th_, s_, vt_, k1_, k2_))
    # The open-loop V_dot sums terms of size |alpha omega| + |v| (|alpha| +
    # |theta_e|) / e + e |v| that cancel to the closed form: compare at a few
    # ulp of that size.
    size = abs(a_ * w_) + abs(v_) * (abs(a_) + abs(th_) + e_ ** 2) / e_
    floor = 16 * EPS * size
    assert abs(V_dot - V_dot_exact) <= floor
    assert V_dot_exact <= 0
    assert abs(V_dot_sat - lam_ * V_dot) <= floor
    assert V_dot_sat <= floor


# ---------------------------------------------------------------- approach
def test_approach_error_zero_on_the_ray():
    r, speed = sp.symbols("r speed", positive=True)
    chi, offset = sp.symbols("chi offset", real=True)
    on_ray = {
        x: x_t + r * sp.cos(chi + beta + offset), y: y_t + r * sp.sin(chi + beta + offset),
        v_tx: speed * sp.cos(chi), v_ty: speed * sp.sin(chi),
    }
    err = approach.approach_angle_error.subs(on_ray)
    # wrap(a) = atan2(sin a, cos a): its sine and cosine are those of the offset.
    sin_, cos_ = err.args
    assert is_zero(sin_ - sp.sin(offset)) and is_zero(cos_ - sp.cos(offset))
    exact = err.subs(offset, 0)
    assert sp.simplify(sp.expand_trig(exact.args[0])) == 0 and sp.simplify(sp.expand_trig(exact.args[1])) == 1
    values = {r: 2, speed: sp.Rational(13, 10), chi: sp.Rational(7, 10), beta: sp.Rational(-4, 10), x_t: 1, y_t: -3}
    assert abs(float(err.subs(values).subs(offset, 0))) < 1e-15
    assert float(err.subs(values).subs(offset, sp.Rational(3, 10))) == pytest.approx(0.3, abs=1e-15)


def test_the_unseen_clearance_is_the_clearance_on_a_fresh_track_and_the_worst_case_after():
    from derivations import unseen

    assert unseen.fresh_identity() == 0
    assert unseen.worst_case_identity() == 0
    # before a_0 nothing is charged
    early = unseen.unseen_clearance.subs({unseen.age: 0, unseen.a0: 0.1, unseen.distance: 2, unseen.d_stop: 1})
    assert early == 1
