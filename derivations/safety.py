"""The safety stop under estimation error: the one-sample distance bound.

The policy (``interception.control.policy``) commands v = 0 when the estimated
distance to the person d_hat is at most the stop threshold
D = d_stop + stop_margin + e_switch + v_max T, or once stopped (the latch),
and otherwise |v| <= min(v_max, brake (d_hat - d_stop)) (the brake limit
and the common-factor saturation). In one sample the robot's displacement is
the chord of eq. (9)'s exact step, of length |v| T |sinc(omega T / 2)| <= |v| T
(``chord_length``). So if |d_hat - d| <= eps, the true distance after the
sample, measured to where the person was, is at least

    L(d_hat) = d_hat - eps - T min(v_max, brake (d_hat - d_stop)),

which is non-decreasing in d_hat when brake T <= 1 (``bound_slopes``), and
the robot moves only when d_hat > D. Hence the robot never closes below

    d_stop + eps_star - eps,  eps_star = D - d_stop - T min(v_max, brake (D - d_stop)),

by its own motion: it stays outside d_stop for every estimation error
eps <= eps_star, and eps_star >= stop_margin + e_switch (``margin_cases``).
It moves only when d_hat > D, so never while the true distance is below
D - eps >= d_stop - eps.
"""

import sympy as sp

from . import kinematics as kin
from .symbols import T, dt, omega, theta, v, v_max, x, y

d_hat, eps, d_stop, stop_margin, e_switch, brake = sp.symbols(
    "dhat epsilon d_stop stop_margin e_switch brake", positive=True)

#: The stop threshold of the policy.
threshold = d_stop + stop_margin + e_switch + v_max * T
#: The speed limit of the policy while moving.
speed_limit = sp.Min(v_max, brake * (d_hat - d_stop))
#: The lower bound on the true distance after one sample.
next_distance_bound = d_hat - eps - T * speed_limit
#: The largest estimation error for which the robot stays outside d_stop.
eps_star = sp.simplify((next_distance_bound.subs(d_hat, threshold) + eps) - d_stop)

#: The length of the exact step of eq. (9) over T: |v| T |sinc(omega T / 2)|.
_step = kin.unicycle_step.subs({x: 0, y: 0, theta: 0, dt: T})
chord_length_squared = sp.simplify(_step[0] ** 2 + _step[1] ** 2)
chord_length_claimed = (v * T * sp.sinc(omega * T / 2)) ** 2


def margin_cases():
    """eps_star - stop_margin - e_switch in each branch of the Min, with the branch's condition.

    Branch v_max: 0. Branch brake (D - d_stop) <= v_max: T (v_max - brake (D - d_stop)) >= 0
    by that condition.
    """
    gap = threshold - d_stop
    return [
        ("speed limit is v_max", sp.simplify(gap - T * v_max - stop_margin - e_switch), sp.S.true),
        ("speed limit is brake (D - d_stop)", sp.simplify(gap - T * brake * gap - stop_margin - e_switch),
         brake * gap <= v_max),
    ]


def bound_slopes():
    """d L / d d_hat in each branch of the Min: 1, and 1 - brake T (>= 0 when brake T <= 1)."""
    return [sp.diff(next_distance_bound.subs(speed_limit, v_max), d_hat),
            sp.diff(next_distance_bound.subs(speed_limit, brake * (d_hat - d_stop)), d_hat)]
