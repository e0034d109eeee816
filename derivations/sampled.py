"""The loop as it runs: eq. (14) held for a sample, saturated, with the goal fixed or moving.

Sampled loop (fixed goal). At a sample the controller computes (v, omega)
from the error coordinates (eq. 14), scales both by the common factor lambda
(saturation) and holds them for T; the robot follows the exact flow of eq. (9)
under constant inputs (``kinematics.unicycle_step``). Along that flow the
error coordinates are those of eqs. (10)-(12) at the moved pose, and
V of eq. (17) changes at the rate ``hold_rate``: eq. (18) (first line,
``lyapunov.V_dot_open_loop``) evaluated at the moved errors with the held
commands. If ``hold_rate < 0`` for every time ``s`` in [0, T] then
V(k+1) < V(k) (the mean value theorem): that is what the certifier checks.

The moved errors are computed in the world frame whose x axis is the line of
sight at the sample (goal at (e, 0), robot at the origin with heading -alpha,
desired heading -theta_e): the bearing after the move is then an atan2 near
the positive x axis, away from its branch cut, and alpha, theta_e are
continued, not wrapped. Wrapping to (-pi, pi] can only make |alpha|,
|theta_e| smaller, so a decrease of the continued V is a decrease of the
wrapped one.

Moving goal. ``moving_goal_rate`` is V_dot of eq. (15) plus the terms a goal
with velocity (u_1, u_2) in F_R and heading rate omega^* adds
(``lyapunov.moving_goal_extra``), with the law unsaturated or scaled by
lambda.
"""

import sympy as sp

from . import control as ctl
from . import error_system as es
from . import kinematics as kin
from . import lyapunov as lyap
from .cache import cached
from .symbols import alpha, dt, e, k1, k2, lam, omega, omega_max, sigma, theta, theta_e, v, v_max, vt_norm, x, y

#: Time since the sample, 0 <= s <= T.
s = sp.Symbol("s", nonnegative=True)

#: Eq. (14) at the sample, with sigma = alpha - theta_e.
_law = {k: ctl.law[k].subs(sigma, alpha - theta_e) for k in ("v", "omega")}
#: The common factor of the saturation for that command.
saturation = ctl.saturation_factor.subs({v: _law["v"], omega: _law["omega"]}, simultaneous=True)
#: The held commands (v, omega) = lambda * eq. (14).
held = {"v": saturation * _law["v"], "omega": saturation * _law["omega"]}

# The pose after s under the held commands, in the line-of-sight frame.
_start = {x: 0, y: 0, theta: -alpha}
_pose = kin.unicycle_step.subs(_start).subs(dt, s)
_world = {es.g_x: e, es.g_y: 0, es.theta_star: -theta_e, x: _pose[0], y: _pose[1], theta: _pose[2]}
#: The error coordinates after s, eqs. (10)-(12) at the moved pose (continued, not wrapped).
moved = {k: es.world_coordinates[k].subs(_world) for k in ("e", "alpha", "theta_e")}


def _along_flow(expr):
    """An expression of (e, alpha, theta_e, v, omega) at the moved errors, under the held commands."""
    moving = {e: sp.Symbol("_e"), alpha: sp.Symbol("_al"), theta_e: sp.Symbol("_th")}
    expr = expr.subs(moving, simultaneous=True)
    expr = expr.subs({moving[k]: moved[str(k)] for k in moving}, simultaneous=True)
    return expr.subs({v: held["v"], omega: held["omega"]}, simultaneous=True)


#: d/ds V(errors after s) under the held, saturated commands: eq. (18), first line, along the flow.
hold_rate = cached("sampled.hold_rate", lambda: _along_flow(lyap.V_dot_open_loop))
#: The arguments of ``hold_rate``.
hold_rate_args = (e, alpha, theta_e, vt_norm, s, k1, k2, v_max, omega_max)
#: V of eq. (17) after s under the held commands, for the simulation checks.
V_moved = cached("sampled.V_moved", lambda: _along_flow(lyap.V))

# ------------------------------------------------------------------ moving goal
#: Bounds on the goal's motion: speed |u| <= delta (m/s) and heading rate |omega^*| <= w (rad/s).
delta, w = sp.symbols("delta w", nonnegative=True)
_extra = lyap.moving_goal_extra.subs(sigma, alpha - theta_e)
_A = sp.diff(_extra, es.u1)
_B = sp.diff(_extra, es.u2)
#: The goal's terms of V_dot are linear in (u_1, u_2, omega^*): u . (A, B) - theta_e omega^*
#: (``moving_goal_linear`` is zero), so their largest value over |u| <= delta, |omega^*| <= w
#: is delta |(A, B)| + w |theta_e|.
moving_goal_linear = sp.simplify(_extra - (_A * es.u1 + _B * es.u2 - theta_e * es.omega_star))
#: The largest V_dot over those goal motions, with the saturated law (lambda * eq. 18 + the goal's terms).
moving_goal_worst = (saturation * lyap.V_dot_claimed.subs(sigma, alpha - theta_e)
                     + delta * sp.sqrt(_A ** 2 + _B ** 2) + w * sp.Abs(theta_e))
#: Its arguments.
moving_goal_args = (e, alpha, theta_e, vt_norm, delta, w, k1, k2, v_max, omega_max)

# ------------------------------------------------------------------ at the sample
#: ``hold_rate`` at s = 0: lambda times the closed-loop V_dot of eq. (18). It
#: follows from the saturation identity (V_dot is linear in v, omega) and the
#: closed-loop identity, both proven in ``lyapunov``; written in this form the
#: ball arithmetic sees the cancellations that the composed form hides.
hold_rate_at_sample = saturation * lyap.V_dot_claimed.subs(sigma, alpha - theta_e)

# ------------------------------------------------------------------ Taylor form in the period
# Under held (v, omega) the errors follow the fixed-goal rates of eqs. (10)-(12),
# f = (e_dot, alpha_dot, theta_e_dot), and along that flow d/ds W(errors) = L W with
# L W = grad W . f (the commands are constant). With h(s) = hold_rate,
#     V(k+1) - V(k) = int_0^T h = T h(0) + T^2/2 h'(0) + T^3/6 h''(xi),  xi in [0, T]
# (Taylor with the Lagrange remainder; h is smooth while e > 0), and
# h(0) = hold_rate_at_sample, h'(0) = rate_d1 at the sample, h''(xi) = rate_d2 at the
# errors after xi (``moved`` at s = xi) with the same held commands.
_state = (e, alpha, theta_e)
_flow = tuple(es.fixed_goal_rates[str(k)] for k in _state)


def lie(expr):
    """The derivative of ``expr(e, alpha, theta_e, v, omega)`` along the flow under held (v, omega)."""
    return sum(sp.diff(expr, k) * f for k, f in zip(_state, _flow))


#: d/ds of V_dot (eq. 18, first line) along the held flow, a function of the errors and (v, omega).
rate_d1 = cached("sampled.rate_d1", lambda: sp.expand(lie(lyap.V_dot_open_loop)))
#: d^2/ds^2 of V_dot along the held flow, of the errors and (v, omega).
rate_d2 = cached("sampled.rate_d2", lambda: sp.expand(lie(rate_d1)))
#: The arguments of ``rate_d1`` and ``rate_d2``.
rate_args = (e, alpha, theta_e, v, omega)
#: h'(0): ``rate_d1`` at the sample under the held commands.
hold_rate_d1_at_sample = rate_d1.subs({v: held["v"], omega: held["omega"]}, simultaneous=True)
#: The errors after s and the held commands, of ``hold_rate_args``: where ``rate_d2`` is evaluated.
moved_and_held = tuple(moved[k].subs({v: held["v"], omega: held["omega"]}, simultaneous=True)
                       for k in ("e", "alpha", "theta_e")) + (held["v"], held["omega"])
#: How far the errors can move within s under the held commands: |e_dot| <= |v| and, while
#: e >= e(0) - |v| s > 0, |theta_e_dot| <= |v| / e and |alpha_dot| <= |omega| + |v| / e (the
#: fixed-goal rates of eqs. 10-12). The errors after xi in [0, s] lie within these of the
#: errors at the sample: the enclosure where ``rate_d2`` is bounded.
_e_low = e - sp.Abs(v) * s
reach = (sp.Abs(v) * s, (sp.Abs(omega) + sp.Abs(v) / _e_low) * s, sp.Abs(v) / _e_low * s)
#: The arguments of ``reach``: the errors and the commands at the sample, and s.
reach_args = (e, v, omega, s)

# h1 as the quadratic form it is: rate_d1 is homogeneous of degree 2 in (v, omega) (the rates
# are linear in the commands), rate_d1 = a_vv v^2 + a_vw v omega + a_ww omega^2, so under
# lambda * eq. (14) it is lambda^2 (omega (a_ww omega + a_vw v) + a_vv v^2). Written so, the
# cancellation at alpha = 0 (where a_ww omega + a_vw v vanishes for eq. 14) is in one factor,
# which ball arithmetic then sees.
_a_vv = sp.diff(rate_d1, v, 2) / 2
_a_vw = sp.diff(rate_d1, v, omega)
_a_ww = sp.diff(rate_d1, omega, 2) / 2
#: Zero: rate_d1 is that quadratic form.
rate_d1_quadratic_residual = sp.expand(rate_d1 - (_a_vv * v ** 2 + _a_vw * v * omega + _a_ww * omega ** 2))
_on_law = {v: _law["v"], omega: _law["omega"]}
_gain = ctl.gain.subs(sigma, alpha - theta_e)
#: a_ww omega + a_vw v under eq. (14), grouped: theta_e (sinc alpha - cos alpha) vanishes with alpha.
inner_form = k2 * alpha + _gain * sp.cos(alpha) * (theta_e * (sp.sinc(alpha) - sp.cos(alpha)) - alpha * sp.cos(alpha)
                                                  - sp.sin(alpha) - e ** 2 * sp.sin(alpha))
#: Zero: ``inner_form`` is a_ww omega + a_vw v under eq. (14) (a_ww = 1).
inner_form_residual = sp.expand((_a_ww * omega + _a_vw * v).subs(_on_law, simultaneous=True) - inner_form)
#: h'(0) in the factored form (equal to ``hold_rate_d1_at_sample``): v = gain e cos(alpha) under eq. (14).
hold_rate_d1_factored = saturation ** 2 * (_law["omega"] * inner_form
                                           + _gain ** 2 * sp.cos(alpha) ** 2 * sp.expand(_a_vv * e ** 2))

# ------------------------------------------------------------------ the bracket over the common factor
# h0 + s/2 h1 = lambda (V_dot of eq. 18 + s/2 lambda P) with P the bracket of ``hold_rate_d1_factored``:
# h0 has lambda as a factor and h1 has lambda^2. Near the origin h0 is a small negative number, and
# the ball of lambda times a ball of V_dot is far wider than the product is (the dependency on
# lambda, which varies with theta_e and v_t across the box); with lambda out, the sign is that of the
# reduced bracket. In it lambda P is written with the held commands (v_h, omega_h) = lambda eq. (14)
# as arguments, lambda P = omega_h inner_form + v_h gain cos(alpha) a_vv e (v_h = lambda gain e cos alpha),
# so that the certifier can bound them by the limits (|v_h| <= v_max, |omega_h| <= omega_max: the
# saturation lemma) besides their own enclosure.
v_h, omega_h = sp.symbols("v_h omega_h", real=True)
bracket_reduced = (lyap.V_dot_claimed.subs(sigma, alpha - theta_e)
                   + s / 2 * (omega_h * inner_form + v_h * _gain * sp.cos(alpha) * sp.expand(_a_vv * e ** 2) / e))
#: The arguments of ``bracket_reduced``: those of ``hold_rate`` and the held commands.
bracket_reduced_args = hold_rate_args + (v_h, omega_h)
#: Zero: h0 + s/2 h1 = lambda * ``bracket_reduced`` at the held commands.
bracket_reduced_residual = sp.expand(
    hold_rate_at_sample + s / 2 * hold_rate_d1_factored
    - saturation * bracket_reduced.subs({v_h: held["v"], omega_h: held["omega"]}, simultaneous=True))
