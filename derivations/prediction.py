"""Prediction of the target, eq. (8), and the goal it defines for eq. (10).

The goal of the controller is where the target (or the stand-off point in
front of it) will be after a horizon tau, expressed in the current robot
frame: tau = n T as in the paper, or the time to go, the time a robot needs
to get there.
"""

import sympy as sp

from . import kinematics as kin
from .symbols import rotation, sigma, tau, theta, v_max, x, y, xs1, xs2

d_standoff = sp.Symbol("d_stop", positive=True)

#: The goal in F_R (xi_1^*, xi_2^*), as used by eqs. (10)-(11).
goal = sp.Matrix([xs1, xs2])

# The target's position after tau, at its current world velocity, seen from
# the robot's current pose (eq. 3 applied to the future target position).
_future_world = kin.target_position + kin.target_velocity * tau
_future_relative = (rotation(theta).T * (_future_world - sp.Matrix([x, y])))

#: Eq. (8), derived: the predicted target in F_R moves with the target's own
#: velocity v_t^R, xi^* = xi + v_t^R tau. This is the default.
predicted_target = kin._in_robot_frame(_future_relative)

#: Eq. (8) as printed: the increment is xi_dot n T, with xi_dot from eq. (6),
#: which contains the robot's own motion (v, omega).
paper_predicted_target = kin.xi + kin.paper_relative_position_rate * tau

#: Eq. (8) in F_W as printed: (x^*, y^*) = (x, y) + R(theta) (xi + Delta xi).
paper_predicted_world = sp.Matrix([x, y]) + rotation(theta) * paper_predicted_target

#: The stand-off point: where the robot should stand to face the target from
#: distance d_stop along the desired heading sigma (eq. 12), in F_R. The
#: paper's goal is the target itself, which the safety stop never lets the
#: robot reach, so the approach angle at the stop is not what Theorem 1
#: controls; with this goal, e -> 0 and theta_e -> 0 at the stop itself.
standoff_point = kin.xi - d_standoff * sp.Matrix([sp.cos(sigma), sp.sin(sigma)])

# ---------------------------------------------------------------- time to go
# The horizon of eq. (8) set from the geometry instead of a fixed n T: the
# time at which a robot at speed v_max could reach the target's position
# (the runtime passes the stand-off point for xi and a planning speed for v_max).

tau_max = sp.Symbol("tau_max", positive=True)
_meeting_point = kin.xi + kin.vR * tau
#: Meeting condition |xi + v_t^R tau|^2 = (v_max tau)^2: a robot at full speed
#: reaches the target's position at tau. A quadratic a2 tau^2 + a1 tau + a0.
meeting_condition = sp.expand((_meeting_point.T * _meeting_point)[0] - (v_max * tau) ** 2)
a2, a1, a0 = sp.Poly(meeting_condition, tau).all_coeffs()
discriminant = sp.expand(a1 ** 2 - 4 * a2 * a0)
#: The smallest non-negative root, written as 2 a0 / (-a1 + sqrt(D)): the form
#: that stays valid when a2 = 0 (a target as fast as the robot).
meeting_time = 2 * a0 / (-a1 + sp.sqrt(discriminant))
#: The horizon: the meeting time clipped to [0, tau_max], and tau_max where the
#: target cannot be caught at v_max (D < 0, or no positive root). The arguments
#: of sqrt and of the division are guarded, because casadi evaluates both
#: branches of a choice.
_denominator = -a1 + sp.sqrt(sp.Max(discriminant, 0))
_catchable = sp.And(discriminant >= 0, _denominator > 0)
time_to_go = sp.Piecewise(
    (0, a0 <= 0),
    (sp.Min(2 * a0 / sp.Piecewise((_denominator, _catchable), (1, True)), tau_max), _catchable),
    (tau_max, True),
)

# ------------------------------------------------------------ the goal horizon
# time_to_go leaps from the meeting time to tau_max where the meeting equation
# loses its root (a target faster than the robot, D -> 0): the goal jumps by
# |v_t| tau_max. The goal's horizon keeps the meeting time wherever it exists
# and, where it does not, takes the meeting time of the slowest robot that
# could still meet the target: the double root of the meeting equation at the
# speed v_c with D(v_c) = 0. At v_c = v_max (the boundary) that is the meeting
# time itself; it grows without bound as the target stops closing (a1 -> 0-),
# where it joins tau_max, the horizon of a target that walks away.

_v_c2 = sp.Symbol("v_c2", positive=True)  # v_c^2
_critical = sp.solve(discriminant.subs(v_max, sp.sqrt(_v_c2)), _v_c2)
assert len(_critical) == 1
#: The meeting time at the critical speed v_c (the double root -a1 / (2 a2) at
#: v_max = v_c): 2 a0 / (-a1) = |xi|^2 / (-xi . v_t^R), which does not depend
#: on v_max. It is also the time at which the target crosses the line through
#: the robot perpendicular to the line of sight.
critical_meeting_time = sp.simplify((-a1 / (2 * a2)).subs(v_max, sp.sqrt(_critical[0])))
assert sp.simplify(critical_meeting_time - 2 * a0 / (-a1)) == 0
#: Its difference from the double root -a1 / (2 a2) at v_max: D / (2 a1 a2),
#: zero on the boundary D = 0, where it is the meeting time.
critical_minus_double_root = sp.factor(sp.together(critical_meeting_time + a1 / (2 * a2)))
assert sp.simplify(critical_minus_double_root - discriminant / (2 * a1 * a2)) == 0
#: The horizon of the goal: the meeting time (time_to_go) where a robot at
#: v_max can meet the target; else the critical meeting time while the target
#: closes (a1 < 0), and tau_max when it does not; clipped to tau_max. A
#: continuous function of (xi, v_t^R). Divisions guarded as in time_to_go.
goal_horizon = sp.Piecewise(
    (0, a0 <= 0),
    (sp.Min(2 * a0 / sp.Piecewise((_denominator, _catchable), (1, True)), tau_max), _catchable),
    (sp.Min(2 * a0 / sp.Piecewise((-a1, a1 < 0), (1, True)), tau_max), a1 < 0),
    (tau_max, True),
)

# ------------------------------------------------------- the slow-walker blend
# A target slower than v_walk_min has no reliable walking direction; the
# desired heading is then the line of sight. A switch at v_walk_min moves the
# stand-off point by up to 2 d_stop in one step. No continuous heading can join
# the two (the walking direction turns once round as v_t^R turns once round
# near 0, the line of sight does not), but the stand-off point can: it is the
# blend of the two stand-off points, with a weight that rises from 0 at
# v_walk_min / 2 to 1 at v_walk_min (v_walk_min > 0).

v_walk_min = sp.Symbol("v_walk_min", positive=True)
sigma_walk, sigma_sight = sp.symbols("sigma_walk sigma_sight", real=True)
walk_weight_symbol = sp.Symbol("w", nonnegative=True)
_speed = sp.sqrt(kin.vR[0] ** 2 + kin.vR[1] ** 2)
#: Weight of the walking direction: 0 below v_walk_min / 2, 1 from v_walk_min,
#: linear between (Lipschitz in v_t^R with constant 2 / v_walk_min).
walking_weight = sp.Min(sp.Max(2 * _speed / v_walk_min - 1, 0), 1)
_blend = (walk_weight_symbol * sp.Matrix([sp.cos(sigma_walk), sp.sin(sigma_walk)])
          + (1 - walk_weight_symbol) * sp.Matrix([sp.cos(sigma_sight), sp.sin(sigma_sight)]))
#: The blended stand-off point: w (stand-off along sigma_walk) + (1 - w)
#: (stand-off along sigma_sight), at distance at most d_stop from the target.
blended_standoff_point = kin.xi - d_standoff * _blend
assert sp.simplify(blended_standoff_point.subs(walk_weight_symbol, 1)
                   - standoff_point.subs(sigma, sigma_walk)) == sp.zeros(2, 1)
#: The desired heading of the blend: the direction of the blended unit vectors
#: (sigma_walk at w = 1, sigma_sight at w = 0).
blended_heading = sp.atan2(_blend[1], _blend[0])
