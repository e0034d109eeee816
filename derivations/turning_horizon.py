"""The horizons over a turn: what the steps of their searches evaluate.

Over an arc (``turning.py``) or a fading turn (``fading.py``) the point the
robot aims at (the person, or the stand-off point in their walking frame)
moves along p(tau) with the velocity u(tau) = p'(tau), and neither the time
to go, the first root of |p(tau)| = v_max tau, nor the least-lag time, the
minimiser of f(tau) / tau with f = |p(tau)|^2 - (v_max tau)^2 (eq. 8's
horizon, ``prediction.py``), has a closed form. The runtime
(``interception.estimation.turning``) finds both by a fixed number of steps;
here are, for any point given by p and u at tau:

* the gap g = |p| - v_max tau between the point and the robot's reach, and
  its rate dg/dtau = p.u / |p| - v_max (the Newton steps of the time to go);
* a bound L on |dg/dtau| from the motion of the turn (the safe steps
  tau + g / L, which cannot pass a root): |dg/dtau| <= |u| + v_max, and the
  point's speed is at most |v_t^R| + |omega_t| |s - xi| on an arc and on a
  fading turn alike (the person's speed is constant, the offset s - xi turns
  at most at |omega_t|);
* the criterion k = tau^2 d(f / tau)/dtau = 2 tau p.u - |p|^2 - (v_max tau)^2,
  whose root is the least-lag time, and the lag f / tau itself;
* the start of the Newton steps on k: the least-lag time of the point moving
  straight at its present velocity, ``prediction.least_lag_time``,
  sqrt(a0 / a2).
"""

import sympy as sp

from . import fading
from . import kinematics as kin
from . import prediction
from . import turning
from .symbols import tau, v_max

#: The point and its velocity at tau (F_R).
p1, p2, u1, u2 = sp.symbols("p_1 p_2 u_1 u_2", real=True)
_P = sp.Matrix([p1, p2])
_U = sp.Matrix([u1, u2])

# The same quantities for a point moving along any path P(tau): derived by
# differentiating along the path, then written in (p, u).
_path = [sp.Function("P1")(tau), sp.Function("P2")(tau)]
_to_point = {sp.Derivative(_path[0], tau): u1, sp.Derivative(_path[1], tau): u2}


def _along(expr):
    """expr(P(tau)) with P and P' replaced by the point's (p, u) at tau."""
    return expr.subs(_to_point).subs({_path[0]: p1, _path[1]: p2})


_norm_path = sp.sqrt(_path[0] ** 2 + _path[1] ** 2)
_meeting_path = _path[0] ** 2 + _path[1] ** 2 - (v_max * tau) ** 2

# ---------------------------------------------------------------- the gap and its rate
#: The smallest |p|^2 taken in the norm: at p = 0 the rate is p.u / |p|, 0 / 0.
NORM_FLOOR = sp.Float("1e-300")
gap = _along(_norm_path - v_max * tau)
gap_rate = _along(sp.diff(_norm_path - v_max * tau, tau))
assert sp.simplify(gap_rate - ((_P.T * _U)[0] / sp.sqrt(p1 ** 2 + p2 ** 2) - v_max)) == 0
_guarded_norm = sp.sqrt(sp.Max(p1 ** 2 + p2 ** 2, NORM_FLOOR))
_norm = sp.sqrt(p1 ** 2 + p2 ** 2)
#: g and dg/dtau as evaluated, |p| = sqrt(max(|p|^2, 1e-300)).
guarded_gap = gap.subs(_norm, _guarded_norm)
guarded_gap_rate = gap_rate.subs(_norm, _guarded_norm)
assert guarded_gap.has(sp.Max) and guarded_gap_rate.has(sp.Max)

# ---------------------------------------------------------------- the rate bound
# |dg/dtau| <= |p.u| / |p| + v_max <= |u| + v_max (Cauchy-Schwarz), and the
# point's velocity is the person's, of constant speed |v_t^R|, plus the offset
# s - xi turning at the person's present turn rate (omega_t on the arc,
# omega_t exp(-lambda tau) <= |omega_t| on the fading turn), of constant length.
_vR = sp.Matrix([kin.vR[0], kin.vR[1]])
_offset = sp.Matrix([fading.s1, fading.s2]) - kin.xi
_J = sp.Matrix([[0, -1], [1, 0]])


def _squared(vector):
    return sp.simplify((vector.T * vector)[0])


assert _squared(turning.predicted_velocity) == sp.expand(_squared(_vR))
assert sp.simplify(_squared(fading.predicted_velocity) - _squared(_vR)) == 0
_turning_offset = fading.standoff_velocity - fading.predicted_velocity
assert sp.simplify(_squared(_turning_offset) - fading.turn_rate_after ** 2 * _squared(_offset)) == 0
assert sp.simplify(turning.standoff_velocity - _vR - turning.omega_t * _J * _offset) == sp.zeros(2, 1)
#: L: |dg/dtau| <= L for the stand-off point s of a person at xi (s = xi: the person).
gap_rate_bound = (sp.sqrt(_squared(_vR)) + sp.Abs(turning.omega_t) * sp.sqrt(_squared(_offset)) + v_max)

# ---------------------------------------------------------------- the least lag
_lag_path = _meeting_path / tau
#: k = tau^2 d(f / tau) / dtau: zero at the least-lag time, of the sign of the lag's slope.
lag_criterion = sp.expand(_along(sp.simplify(sp.diff(_lag_path, tau) * tau ** 2)))
assert sp.expand(lag_criterion - (2 * tau * (_P.T * _U)[0] - (p1 ** 2 + p2 ** 2) - (v_max * tau) ** 2)) == 0
#: For the point moving straight at its velocity (eq. 8: p = xi + v_t^R tau, u = v_t^R)
#: k is a2 tau^2 - a0, whose positive root is least_lag_time.
_straight = {p1: kin.xi[0] + kin.vR[0] * tau, p2: kin.xi[1] + kin.vR[1] * tau, u1: kin.vR[0], u2: kin.vR[1]}
assert sp.expand(lag_criterion.subs(_straight) - (prediction.a2 * tau ** 2 - prediction.a0)) == 0
assert sp.simplify(lag_criterion.subs(_straight).subs(tau, prediction.least_lag_time)) == 0
#: The smallest tau in the lag f / tau: the lag of a point at tau = 0 is infinite.
TAU_FLOOR = sp.Float("1e-9")
lag = (p1 ** 2 + p2 ** 2) / sp.Max(tau, TAU_FLOOR) - v_max ** 2 * tau
assert sp.expand(lag.subs(sp.Max(tau, TAU_FLOOR), tau) - _along(_lag_path)) == 0

#: The start of the Newton steps: least_lag_time of the point at tau = 0 moving straight
#: (xi, v_t^R its position and velocity), sqrt(a0 / a2), clipped to tau_max. Where
#: a2 <= a0 / tau_max^2 (the least-lag time beyond tau_max, or none: a point slower than
#: the robot) the divisor a0 / tau_max^2 + 1e-12 gives tau_max, and at a0 = 0 the start 0;
#: no argument of sqrt or of the division is negative or zero.
DIVISOR_FLOOR = sp.Float("1e-12")
_divisor = sp.Max(prediction.a2, prediction.a0 / prediction.tau_max ** 2 + DIVISOR_FLOOR)
lag_start = sp.Min(sp.sqrt(prediction.a0 / _divisor), prediction.tau_max)
assert sp.simplify((prediction.a0 / prediction.a2) - prediction.least_lag_time ** 2) == 0
