"""The interception control law, eq. (14), and the closed loop, eq. (15).

Eq. (14) contains theta_e / alpha, a removable singularity at alpha = 0. The
law is rewritten with sinc(alpha) = sin(alpha) / alpha (sinc(0) = 1), which
is the same function for alpha != 0 and its continuous extension at 0.
"""

import sympy as sp

from .cache import cached
from . import error_system as es
from .symbols import alpha, e, k1, k2, lam, omega, omega_max, sigma, theta_e, v, v_max, vt_norm

#: The common gain factor of eq. (14): k1 (1 + |v_t^R| cos^2 sigma) >= k1 > 0.
gain = k1 * (1 + vt_norm * sp.cos(sigma) ** 2)

#: Eq. (14) as printed.
paper_law = {
    "v": k1 * e * sp.cos(alpha) + k1 * vt_norm * e * sp.cos(sigma) ** 2 * sp.cos(alpha),
    "omega": k2 * alpha
    + k1 * sp.cos(alpha) * sp.sin(alpha) * (1 + theta_e / alpha) * (1 + vt_norm * sp.cos(sigma) ** 2),
}

#: Eq. (14) in the form used by the code: finite at alpha = 0.
law = {
    "v": gain * e * sp.cos(alpha),
    "omega": k2 * alpha + gain * sp.cos(alpha) * (sp.sin(alpha) + theta_e * sp.sinc(alpha)),
}

#: The switch law used near the goal, "omega = k1 (1 + |v_t^R| cos^2 sigma) theta_e"
#: in the paper, whose theta_e is the bearing of eq. (11): alpha here. With v = 0
#: it turns the robot to face the point it is given (d alpha / dt = -omega).
switch_law = {"v": sp.S.Zero, "omega": gain * alpha}


def closed_loop(rates, control):
    """Substitute a control law into an open-loop error system."""
    subs = {v: control["v"], omega: control["omega"]}
    return {k: sp.simplify(r.subs(subs)) for k, r in rates.items()}


#: Eq. (15), derived: eq. (13) (fixed goal) closed by eq. (14).
closed_loop_rates = cached("control.closed_loop_rates",
                           lambda: closed_loop({k: es.fixed_goal_rates[k] for k in ("e", "alpha", "theta_e")}, law))

#: Eq. (15) as printed.
paper_closed_loop = {
    "theta_e": k1 * sp.sin(alpha) * sp.cos(alpha) + k1 * vt_norm * sp.sin(alpha) * sp.cos(alpha) * sp.cos(sigma) ** 2,
    "e": -k1 * e * sp.cos(alpha) ** 2 - k1 * vt_norm * e * sp.cos(alpha) ** 2 * sp.cos(sigma) ** 2,
    "alpha": -k2 * alpha - k1 * theta_e * sp.sin(alpha) * sp.cos(alpha) * (1 + vt_norm * sp.cos(sigma) ** 2) / alpha,
}

# ------------------------------------------------------------------ saturation
_abs_v, _abs_w = sp.symbols("|v| |omega|", nonnegative=True)
#: The common factor in (0, 1] that brings (v, omega) within the limits:
#: lambda = 1 / max(1, |v| / v_max, |omega| / omega_max).
saturation_factor = 1 / sp.Max(1, sp.Abs(v) / v_max, sp.Abs(omega) / omega_max)
saturated = {"v": saturation_factor * v, "omega": saturation_factor * omega}


def saturation_cases():
    """The three cases of the max in ``saturation_factor``.

    Each case is (condition that selects it, lambda there, lambda |v|, lambda |omega|).
    In every case lambda |v| <= v_max and lambda |omega| <= omega_max follow from
    the condition by one division, which the tests check symbolically.
    """
    return [
        ("max is 1", sp.S.One, _abs_v, _abs_w),
        ("max is |v|/v_max", v_max / _abs_v, v_max, v_max * _abs_w / _abs_v),
        ("max is |omega|/omega_max", omega_max / _abs_w, omega_max * _abs_v / _abs_w, omega_max),
    ]


#: A common factor applied to both commands.
scaled = {"v": lam * v, "omega": lam * omega}
