"""The stability argument: eqs. (17), (18) and the LaSalle step (21)-(24).

What is proven here, exactly:

* along the fixed-goal error system (13), V_dot is linear in (v, omega)
  (the second line of eq. 18);
* closed by eq. (14), V_dot = -k1 (1 + |v_t^R| cos^2 sigma) e^2 cos^2 alpha
  - k2 alpha^2 identically (``closed_loop_identity`` simplifies to 0);
* V_dot <= 0, and V_dot = 0 on the whole set {e = 0, alpha = 0}, whatever
  theta_e: V_dot is negative semi-definite, not negative definite as the
  "< 0" of eq. (18) says;
* on that set, d alpha / dt -> -k1 (1 + |v_t^R| cos^2 sigma) theta_e as
  alpha -> 0 (sin(alpha)/alpha -> 1), so the set is invariant only where
  theta_e = 0 (eq. 23): LaSalle gives convergence to the origin;
* scaling both commands by one factor lambda in (0, 1] scales V_dot by
  lambda, so saturation by a common factor keeps V_dot <= 0.

For a moving goal, V_dot gains the terms in ``moving_goal_extra``, which
have no sign: the paper's proof covers the fixed goal only.
"""

import sympy as sp

from .cache import cached
from . import control as ctl
from . import error_system as es
from .symbols import alpha, e, k2, lam, omega, theta_e, unsinc, v

#: Eq. (17).
V = (e ** 2 + alpha ** 2 + theta_e ** 2) / 2


def derivative_along(rates):
    """V_dot = e e_dot + alpha alpha_dot + theta_e theta_e_dot."""
    return e * rates["e"] + alpha * rates["alpha"] + theta_e * rates["theta_e"]


#: Eq. (18), first line, along the open-loop system (13) for a fixed goal.
V_dot_open_loop = cached("lyapunov.V_dot_open_loop", lambda: sp.expand(derivative_along(es.fixed_goal_rates)))
#: Eq. (18), second line, as printed.
paper_V_dot_open_loop = v * (-sp.cos(alpha) * e + alpha * sp.sin(alpha) / e + theta_e * sp.sin(alpha) / e) - omega * alpha

#: Eq. (18), closed loop: V_dot with eq. (14) substituted.
V_dot_closed_loop = cached("lyapunov.V_dot_closed_loop",
                           lambda: sp.simplify(unsinc(derivative_along(ctl.closed_loop_rates))))
#: The right-hand side of eq. (18), third line.
V_dot_claimed = -ctl.gain * e ** 2 * sp.cos(alpha) ** 2 - k2 * alpha ** 2
#: Zero, proven by simplification: the Lyapunov identity of eq. (18).
closed_loop_identity = cached("lyapunov.closed_loop_identity", lambda: sp.simplify(V_dot_closed_loop - V_dot_claimed))

#: The extra terms of V_dot for a moving goal (velocity u in F_R, heading rate omega^*).
moving_goal_extra = cached("lyapunov.moving_goal_extra", lambda: sp.simplify(derivative_along(es.moving_goal_extra)))

#: V_dot on the set {e = 0, alpha = 0}: identically zero, whatever theta_e.
V_dot_on_invariant_candidate = V_dot_claimed.subs({e: 0, alpha: 0})

#: The LaSalle step (23): alpha_dot on {e = 0, alpha -> 0}.
alpha_rate_on_set = cached("lyapunov.alpha_rate_on_set",
                           lambda: sp.limit(unsinc(ctl.closed_loop_rates["alpha"]).subs(e, 0), alpha, 0))

#: Scaling (v, omega) by lambda scales V_dot by lambda (eq. 18 is linear in them).
saturation_identity = cached("lyapunov.saturation_identity", lambda: sp.simplify(
    V_dot_open_loop.subs({v: lam * v, omega: lam * omega}, simultaneous=True) - lam * V_dot_open_loop
))
