"""The laws of the baseline interceptors (``interception.interceptors``), for comparison.

They are not the paper's; each is written here once, as the project's laws
are, and generated to casadi. Angles in the robot frame F_R: alpha is the
bearing of the point aimed at, sigma the desired heading relative to the
current one (eq. 12).

* Pure pursuit (velocity pursuit; Shneydor, *Missile Guidance and Pursuit*,
  1998, ch. 2): heading onto the line of sight, ``omega = k2 alpha``, at
  ``v = v_max max(cos alpha, 0)``.
* Proportional navigation (Zarchan, *Tactical and Strategic Missile Guidance*,
  2012, ch. 2): ``omega = N lambda_dot``, with the world-frame line-of-sight rate
  from the relative state of eqs. (3)-(5) and the robot's speed v:
  ``lambda_dot = (xi1 vty_R - xi2 (vtx_R - v)) / |xi|^2`` (the robot's own turn
  cancels: lambda = theta + atan2(xi2, xi1)).
* Impact-angle-constrained optimal guidance (Ryoo, Cho, Tahk, *JGCD* 28(4),
  2005): ``a = V / t_go (6 lambda - 4 gamma - 2 gamma_f)``; with
  alpha = lambda - gamma, sigma = gamma_f - gamma and omega = a / V,
  ``omega = (6 alpha - 2 sigma) / t_go``, t_go = e / v_max kept above T.
"""

import sympy as sp

from .symbols import T, alpha, e, k2, sigma, v, v_max, vR1, vR2, xi1, xi2

#: The navigation constant N of PNG.
N_nav = sp.Symbol("N", positive=True)
#: The smallest |xi|^2 in the line-of-sight rate, m^2 (a robot never gets that close: d_stop).
R2_MIN = sp.Rational(1, 10 ** 6)

#: The forward speed of pursuit and of the impact-angle law: full speed towards a
#: point ahead, none while it is behind.
ahead_speed = v_max * sp.Max(sp.cos(alpha), 0)

pursuit = {"v": ahead_speed, "omega": k2 * alpha}

#: The line-of-sight rate in F_W.
los_rate = (xi1 * vR2 - xi2 * (vR1 - v)) / sp.Max(xi1 ** 2 + xi2 ** 2, R2_MIN)
png = {"omega": N_nav * los_rate}

#: The time to go of the impact-angle law.
t_go = sp.Max(e / v_max, T)
impact_angle = {"v": ahead_speed, "omega": (6 * alpha - 2 * sigma) / t_go}
