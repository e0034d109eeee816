"""Arrival behind a receding person, whether a person can be caught at all,
and the speed from which a robot with a deceleration limit can still stop.

**The lag of eq. (14).** A robot that trails a person walking straight away
from it at speed u, on the line behind them (alpha = theta_e = sigma = 0),
settles where eq. (14) commands v = u: v = k1 (1 + u) e = u, so

    e_lag = u / (k1 (1 + u))                                (``lag``)

behind its goal. The goal is the stand-off point s predicted tau ahead (eq.
8), u tau beyond s, so the robot settles r = e_lag - u tau behind s: with the
time-to-go horizon, a robot r behind s closing at v_plan meets it after
tau = r / (v_plan - u), so r = e (v_plan - u) / v_plan (``trailing_gap``), and
r <= e_lag for every horizon tau >= 0. So the robot settles
``stop_margin + e_lag - u tau`` beyond the stand-off distance d_stop.

**The brake limit.** Near the person the speed is capped at
brake (d - d_stop); matching v = u needs d >= d_stop + u / brake
(``brake_distance``).

A trailing robot settles at the larger of the two, and the stop band of the
policy (d_stop + stop_margin + e_switch + v_max T: the depth e_switch, where
the approach counts as converged, and one sample of travel) must reach beyond
it for the arrival to happen. Widening it by

    w = max(e_lag(u) - u tau - e_switch, u / brake - stop_margin - e_switch, 0)   (``widening``)

treats the settling point as the converged approach: the band's edge lies
v_max T beyond it, so the exponential approach of eq. (14) (or the brake
limit's) enters it in finite time, and the band is no wider than that; the policy gives its own horizon tau (0, the bound e_lag, for a law
without one). The widening is applied only where the robot trails: u is the person's
velocity along the direction from the stand-off point to the person (the
direction the robot arrives from), positive when they walk away from a robot
arriving there, and it is weighted by the cosine between that direction and
the robot's line of sight, so that it vanishes while the robot is still going
round to the side it must arrive from (``trailing_speed``). A person walking
towards the robot, or across its arrival line, widens nothing.

**Unreachable.** A robot at speed v_max from the origin can come within d_stop
of a person at xi moving at v_t iff |xi + v_t t| <= d_stop + v_max t for some
t >= 0: with both sides positive, iff the quadratic q(t) = a t^2 + b t + c <= 0
for some t >= 0, a = |v_t|^2 - v_max^2, b = 2 (xi . v_t - d_stop v_max),
c = |xi|^2 - d_stop^2: iff c <= 0, or a < 0, or b < 0 and (a = 0 or
b^2 >= 4 a c) (``catchable``). A person who is not is out of reach for ever
if they walk on: no controller can catch them.

**Deceleration limit.** A robot at speed v that decelerates at a_max, one
sample after the decision, covers v T + v^2 / (2 a_max) before it stands,
while a person who walks towards it at c (m/s, >= 0) covers c (T + v / a_max).
The largest speed from which it still stands before the clearance
x = d - d_stop is used up is the positive root of
v^2 / (2 a_max) + v (T + c / a_max) + c T = x,

    v_stop(x, c) = 2 (x - c T) / (b + sqrt(b^2 + 2 (x - c T) / a_max)),  b = T + c / a_max
                                                              (``stopping_speed``)

(0 for x <= c T), in the form that has the limit x / T - c as a_max -> oo (then
brake T < 1 makes the brake limit the tighter one except within c / (1/T -
brake) of d_stop, inside the stop band).

**The braking margin.** The plan is made on the estimated distance, which may
be too long: a robot that brakes at a_max spends inside d_stop whatever the
estimate's error exceeds the clearance it set aside. Without a deceleration
limit that binds within one sample (a_max T >= v_max: the robot halts from any
speed within a sample), the stop halts at once on entering the stop band, whose
depth absorbs the error, and the allowance is ``stop_margin``. With one, it is

    m = max(stop_margin, k sigma_r),   k = 3                  (``braking_margin``)

with sigma_r the standard deviation of the estimated distance along the line
of sight (below; the track's sigma_pos, the square root of the largest
eigenvalue of the position covariance, bounds it from above). k = 3 is the
Gaussian one-sided quantile 0.99865 (an estimate too long by more than 3 sigma_r
once in 740 samples), about the chi-square quantile 0.99 of two degrees of
freedom (sqrt(9.21) = 3.03); measured on the recordings and Table I with the
limits (camera + EKF, every sample within 3 m of the person while the robot
drives towards them, 14921), the distance was too long by more than 3 sigma_r
in none (largest 2.98 sigma_r). The braking is planned on the clearance less
m, and the stop band is m deep too, so that the plan's speed, which is 0 where
the clearance less m is used up, still reaches the band. If sigma_r does not
grow from one sample to the next, a robot whose speed is within the stopping
speed of the clearance less m stays within it (the property of
``stopping_speed``), and stands outside d_stop whenever the true distance is at
most m shorter than the estimate.

**The closing speed's allowance.** The plan also uses the person's speed
towards the robot, c_hat = -(xi . v_t^R) / |xi| of the estimate, and a person
who turns into the robot's path closes faster than the filter yet follows. With
a deceleration limit that binds within one sample the plan is made for

    c = max(c_hat + k_c sigma_c, 0),   k_c = 2.2               (``planned_closing``)

(max(c_hat, 0) otherwise, as before). k_c is measured, as the margin's k was
checked: over the same 14921 samples the closing speed was faster than the
estimate by more than k sigma_c in a fraction 0.00135 (the Gaussian one-sided
tail at 3, the margin's) at k = 2.15 on the recordings (1.60 on Table I; largest
2.87), so 2.2 covers the same one-sided probability; the Gaussian 3 would
plan for a slower robot than the filter's errors call for (sigma_c is about
0.29 m/s near the person, 3 sigma_c nearly a walker's speed).

**The deviations along the line of sight.** To first order in the filter's
error, a function f of the relative state z = (v_t^R, xi) (eq. 7's state) has
the standard deviation sqrt(J P J^T), J = df/dz and P the filter's covariance
of z. For the distance |xi|, J = (0, xi / |xi|): sigma_r^2 = xi^T P_xx xi /
|xi|^2, the position covariance along the line of sight (at most its largest
eigenvalue, sigma_pos^2). For the closing speed -(xi . v_t^R) / |xi|,
J = (-xi / |xi|, w (xi2, -xi1) / |xi|^3) with w = xi1 v_ty^R - xi2 v_tx^R:
the velocity's error along the line of sight and the position's across it,
scaled by the tangential speed over the distance
(``line_of_sight_deviation``; |xi|^2 at least 1e-18 m^2, where the line of
sight has no direction).
"""

import sympy as sp

from . import control
from .symbols import T, alpha, e, k1, k2, omega, sigma, tau, theta_e, v, v_max, vt_norm
from .symbols import vR1 as qx, vR2 as qy, xi1 as px, xi2 as py

u = sp.Symbol("u", nonnegative=True)  # the person's speed away from the robot
v_plan, r, brake, d_stop, stop_margin = sp.symbols("v_plan r brake d_stop stop_margin", positive=True)
a_max, clearance = sp.symbols("a_max x", positive=True)
closing = sp.Symbol("c", nonnegative=True)  # the person's speed towards the robot
s1, s2 = sp.symbols("s_1 s_2", real=True)  # the stand-off point in F_R

# ---------------------------------------------------------------- the lag of eq. (14)
_on_line = {alpha: 0, theta_e: 0, sigma: 0, vt_norm: u}
_v_on_line = sp.simplify(control.law["v"].subs(_on_line))
#: e at which eq. (14) on the line behind the goal commands the person's speed u.
lag = sp.solve(sp.Eq(_v_on_line, u), e)[0]

_tau = r / (v_plan - u)  # the meeting time at v_plan with a point receding at u
#: The robot's distance r behind the stand-off point when its goal is e ahead (time-to-go horizon).
trailing_gap = sp.solve(sp.Eq(r + u * _tau, e), r)[0]

#: The distance at which the brake limit brake (d - d_stop) allows the speed u.
brake_distance = d_stop + u / brake

e_switch = sp.Symbol("e_switch", nonnegative=True)
#: How far the stop band must reach beyond its edge for a robot trailing at u with the horizon tau to enter it.
widening = sp.Max(lag - u * tau - e_switch, u / brake - stop_margin - e_switch, 0)

# ---------------------------------------------------------------- who trails, from any side
_n = sp.Matrix([px - s1, py - s2])  # from the stand-off point to the person: the arrival direction
_n_norm = sp.sqrt(_n.dot(_n))
_los_norm = sp.sqrt(px ** 2 + py ** 2)
_receding = sp.Matrix([qx, qy]).dot(_n) / sp.Max(_n_norm, 1e-9)
_aligned = sp.Matrix([px, py]).dot(_n) / sp.Max(_n_norm * _los_norm, 1e-9)
_speed = sp.sqrt(qx ** 2 + qy ** 2)
#: The speed the stop band is widened for: the person's, weighted by the cosine of
#: the robot's line of sight to the side it arrives from (0 when negative).
trailing_speed = _speed * sp.Max(_aligned, 0)

# ---------------------------------------------------------------- the settling point
# A robot that keeps pace with its goal (v = u along the goal's velocity, omega =
# 0) keeps every error coordinate of the moving-goal error system (eq. 13 with the
# goal's velocity) constant (``steady_state_identity``): it has settled where eq.
# (14) commands exactly that. There sigma is the angle from the person's walking
# direction to the desired heading (the robot heads along the walk), theta_e =
# alpha - sigma, and
#   v = g e cos(alpha) = u,   omega = k2 alpha + g sinc(2 alpha) (2 alpha - sigma) = 0,
# g = k1 (1 + u cos^2 sigma) (``steady_omega_identity``), so alpha is a fixed point of
#   phi(alpha) = g sigma / (k2 / sinc(2 alpha) + 2 g),
# of the sign of sigma and, as |phi| grows with sinc(2 alpha), which falls with
# |alpha| < pi / 2: |alpha_1| <= |alpha| <= |alpha_2| for alpha_0 = phi at sinc = 1
# (|alpha_0| < |sigma| / 2), alpha_1 = phi(alpha_0), alpha_2 = phi(alpha_1).
sinc2 = sp.Symbol("S", positive=True)  # sinc(2 alpha) at the settling point
_g = control.gain.subs(vt_norm, u)
phi = _g * sigma / (k2 / sinc2 + 2 * _g)
_alpha0 = phi.subs(sinc2, 1)
_alpha1 = phi.subs(sinc2, sp.sinc(2 * _alpha0))
_alpha2 = phi.subs(sinc2, sp.sinc(2 * _alpha1))
#: The bracket (alpha_1, alpha_2) of the settling bearing alpha of the goal, rad.
settling_bracket = (_alpha1, _alpha2)
# From the settled robot to the person, in the arrival frame (x along the direction
# from the stand-off point to the person, d = d_stop + stop_margin away): the goal
# e (cos, sin)(alpha - sigma) ahead, the stand-off point u tau behind the goal
# along the walk (eq. 8), the person d beyond it; e cos(alpha) = u / g exactly.
d_standoff = sp.Symbol("d", positive=True)
tan_alpha = sp.Symbol("t", real=True)
_w = sp.Matrix([sp.cos(sigma), -sp.sin(sigma)])  # the walking direction in the arrival frame
_goal = (u / _g) * sp.Matrix([sp.cos(sigma) + tan_alpha * sp.sin(sigma), tan_alpha * sp.cos(sigma) - sp.sin(sigma)])
#: The settled robot's offset to the person in the arrival frame, for tan(alpha) = t and the horizon tau.
settling_offset = sp.Matrix([d_standoff, 0]) - u * tau * _w + _goal
#: The time-to-go horizon of a settled robot: it meets its goal, e ahead, at v_plan
#: (e = v_plan tau), for alpha at either end of the bracket.
settled_horizons = tuple(u / (_g * v_plan * sp.cos(a)) for a in settling_bracket)


def _settling_distance(a, horizon):
    r = settling_offset.subs({tan_alpha: sp.tan(a), tau: sp.Min(tau, horizon)})
    return sp.sqrt(r.dot(r))


#: An upper bound on the settled robot's distance to the person. The offset is affine in
#: (tan alpha, tau), so |offset|^2 is convex and its largest value over the bracket's box is
#: at a corner. The horizon is the policy's, but no longer than the settled robot's:
#: farther behind, the horizon is longer, and the point where the robot will settle no farther.
settling_distance = sp.Max(*(_settling_distance(a, h) for a in settling_bracket for h in settled_horizons))

#: The stop band's widening for the settling point (``settling_distance`` against the
#: band's depth d + e_switch; the brake limit's d_stop + u / brake against its own),
#: in full for a person walking away from the side the robot arrives from or across
#: it (cos sigma >= 0), fading to none for one walking straight at it (sigma = pi):
#: the robot meets them, it does not trail.
settling_widening = sp.Min(1, 1 + sp.cos(sigma)) * sp.Max(
    settling_distance - d_standoff - e_switch, u / brake - stop_margin - e_switch, 0)

_cos = sp.Matrix([qx, qy]).dot(_n) / sp.Max(_speed * _n_norm, 1e-9)
_sin = (qx * _n[1] - qy * _n[0]) / sp.Max(_speed * _n_norm, 1e-9)
#: The angle sigma from the person's walking direction to the arrival direction
#: s -> xi (the stand-off point s in F_R), the sigma of ``settling_widening``.
arrival_angle = sp.atan2(_sin, _cos)
#: The widening of the stop band for the person walking at the trailing speed u at the
#: angle sigma to the arrival direction, d = d_stop + stop_margin. It is evaluated on
#: ``trailing_speed`` and ``arrival_angle`` (two generated functions, composed by the
#: policy): substituted here, sympy would compare the corners' square roots afresh
#: for each of the many copies of the angle.
with sp.evaluate(False):  # the corners are compared once, in settling_distance
    band_widening = settling_widening.xreplace({d_standoff: d_stop + stop_margin})


def steady_state_identity():
    """The moving-goal error system's rates for a robot moving with the goal: all 0."""
    from . import error_system as es
    keep_pace = {v: u, es.u1: u, es.u2: 0, es.omega_star: 0, omega: 0}
    return {k: sp.simplify(r.subs(keep_pace)) for k, r in es.moving_goal_rates.items()}


def steady_omega_identity():
    """Eq. (14)'s omega at theta_e = alpha - sigma minus k2 alpha + g sinc(2 alpha) (2 alpha - sigma): 0."""
    omega_law = control.law["omega"].subs({theta_e: alpha - sigma, vt_norm: u}).replace(sp.sinc, lambda z: sp.sin(z) / z)
    want = k2 * alpha + _g * sp.sin(2 * alpha) / (2 * alpha) * (2 * alpha - sigma)
    return sp.simplify(sp.expand_trig(omega_law - want))


def settling_identity():
    """Behind the person (sigma = 0) the bracket is alpha = 0 and the settled robot
    d + lag - u tau from the person on their path (the lag of eq. 14): (0, 0)."""
    assert all(a.subs(sigma, 0) == 0 for a in settling_bracket)
    r = settling_offset.subs({sigma: 0, tan_alpha: 0})
    return sp.simplify(r[0] - (d_standoff + lag - u * tau)), sp.simplify(r[1])


# ---------------------------------------------------------------- unreachable
_qa = qx ** 2 + qy ** 2 - v_max ** 2
_qb = 2 * (px * qx + py * qy - d_stop * v_max)
_qc = px ** 2 + py ** 2 - d_stop ** 2
#: 1 if a robot at v_max from the origin can come within d_stop of the person (xi, v_t^R) at some t >= 0, else 0.
catchable = sp.Piecewise(
    (1, _qc <= 0), (1, _qa < 0),
    (1, sp.And(_qb < 0, sp.Or(sp.Eq(_qa, 0), _qb ** 2 - 4 * _qa * _qc >= 0))),
    (0, True))
#: The meeting quadratic q(t) (``catchable`` asks whether it is <= 0 somewhere on t >= 0).
meeting_quadratic = (_qa, _qb, _qc)

# ---------------------------------------------------------------- deceleration limit
_stop_distance = v * T + v ** 2 / (2 * a_max) + closing * (T + v / a_max)
_root = [s for s in sp.solve(sp.Eq(_stop_distance, clearance), v)
         if s.subs({T: 1, a_max: 1, clearance: 3, closing: 1}) > 0][0]
_b = T + closing / a_max
_slack = sp.Max(clearance - closing * T, 0)
#: The largest speed from which braking at a_max (after one sample) stands within the clearance x
#: against a person closing at c (rationalized; 0 when x <= c T).
stopping_speed = 2 * _slack / (_b + sp.sqrt(_b ** 2 + 2 * _slack / a_max))


sigma_range = sp.Symbol("sigma_r", nonnegative=True)  # the estimated distance's standard deviation
#: How many standard deviations of the estimated distance the braking margin covers: the
#: Gaussian one-sided quantile 0.99865, about the chi-square quantile 0.99 of two degrees
#: of freedom (sqrt(9.21) = 3.03).
RANGE_QUANTILE = 3
#: The clearance set aside for the estimate's error of the distance: stop_margin, and with a
#: deceleration limit that binds within one sample (a_max T < v_max) at least RANGE_QUANTILE
#: standard deviations of the estimated distance.
braking_margin = sp.Piecewise((stop_margin, a_max * T >= v_max),
                              (sp.Max(stop_margin, RANGE_QUANTILE * sigma_range), True))

# ---------------------------------------------------------------- the line of sight's deviations
#: The filter's covariance of its state [v_tx^R, v_ty^R, xi1, xi2] (eq. 7's order), in blocks:
#: Pvv of the velocity, Pxx of the position, Pvx[i, j] = cov(v_i, xi_j).
Pvv11, Pvv12, Pvv22 = sp.symbols("Pvv11 Pvv12 Pvv22", real=True)
Pvx11, Pvx12, Pvx21, Pvx22 = sp.symbols("Pvx11 Pvx12 Pvx21 Pvx22", real=True)
Pxx11, Pxx12, Pxx22 = sp.symbols("Pxx11 Pxx12 Pxx22", real=True)
state_covariance = sp.Matrix([[Pvv11, Pvv12, Pvx11, Pvx12], [Pvv12, Pvv22, Pvx21, Pvx22],
                              [Pvx11, Pvx21, Pxx11, Pxx12], [Pvx12, Pvx22, Pxx12, Pxx22]])
_estimator_state = (qx, qy, px, py)
#: The distance |xi| and the person's speed towards the robot -(xi . v_t^R) / |xi| (the c
#: of ``stopping_speed`` before it is clipped at 0), functions of the relative state.
line_of_sight = (_los_norm, -(px * qx + py * qy) / _los_norm)
#: |xi|^2 is taken as at least LOS_GUARD^2 in the gradients (m): at the robot the line of
#: sight has no direction; there the deviations stay finite (the distance's 0, the closing
#: speed's large: the tangential velocity over |xi|), and both are used only at a distance.
LOS_GUARD = sp.Rational(1, 10 ** 9)
_guarded = {px ** 2 + py ** 2: sp.Max(px ** 2 + py ** 2, LOS_GUARD ** 2)}


def _deviation(f):
    """sqrt(J P J^T), J the gradient of f with respect to the estimator state (first order),
    written J = K / |xi|: K P K^T / |xi|^2, with |xi|^2 at least LOS_GUARD^2."""
    K = sp.Matrix([[sp.factor(sp.diff(f, s) * _los_norm) for s in _estimator_state]])
    form = (K * state_covariance * K.T)[0] / (px ** 2 + py ** 2)
    return sp.sqrt(sp.Max(form.xreplace(_guarded), 0))


#: The standard deviations of the estimated distance (sigma_r) and of the estimated closing
#: speed (sigma_c) along the line of sight, to first order in the filter's error.
range_deviation, closing_deviation = (_deviation(f) for f in line_of_sight)

sigma_closing = sp.Symbol("sigma_c", nonnegative=True)  # the estimated closing speed's standard deviation
closing_estimate = sp.Symbol("c_hat", real=True)  # the estimated closing speed, negative when receding
#: How many standard deviations of the estimated closing speed the braking plan adds to it.
CLOSING_QUANTILE = sp.Rational(11, 5)
#: The person's speed towards the robot the braking plan is made for (the c >= 0 of
#: ``stopping_speed``): the estimate's, max(c_hat, 0), and with a deceleration limit that
#: binds within one sample (a_max T < v_max) max(c_hat + k_c sigma_c, 0).
planned_closing = sp.Piecewise((sp.Max(closing_estimate, 0), a_max * T >= v_max),
                               (sp.Max(closing_estimate + CLOSING_QUANTILE * sigma_closing, 0), True))


def stopping_speed_identity():
    """The rationalized form minus the root of the stopping distance = x, where x > c T: 0."""
    return sp.simplify((stopping_speed.subs(_slack, clearance - closing * T)) - _root)


def lag_identity():
    """Eq. (14) on the line at e = lag, minus u: 0."""
    return sp.simplify(_v_on_line.subs(e, lag) - u)


def gap_bound():
    """lag - trailing_gap at e = lag: u^2 / (k1 (1 + u) v_plan) >= 0, so the gap never exceeds the lag."""
    return sp.factor(sp.simplify(lag - trailing_gap.subs(e, lag)))
