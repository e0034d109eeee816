"""Prediction of the target, eq. (8), and the goal it defines for eq. (10).

The goal of the controller is where the target (or the stand-off point in
front of it) will be after a horizon tau, expressed in the current robot
frame: tau = n T as in the paper, or the time to go, the time a robot needs
to get there.
"""

import math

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
# and, where it does not, takes the horizon at which the robot falls least
# behind per unit time: the minimiser of f(tau) / tau, f the meeting condition
# |xi + v_t^R tau|^2 - (v_max tau)^2. Where f has a double root (D = 0) the
# minimum of f / tau is 0, at that root, so the two agree on the boundary; as
# a2 -> 0+ it grows without bound, as the meeting time of a target slightly
# slower than the robot and walking away does (both then clipped to tau_max).

#: The stationary point of f(tau) / tau for tau > 0 (a2 > 0: a target faster
#: than the robot): tau^2 = a0 / a2.
least_lag_time = [r for r in sp.solve(sp.diff(meeting_condition / tau, tau), tau)
                  if r.could_extract_minus_sign() is False][0]
assert sp.simplify(least_lag_time ** 2 - a0 / a2) == 0
#: On the boundary D = 0 (a0 = a1^2 / (4 a2), a1 < 0) it is the double root
#: -a1 / (2 a2), the meeting time: a0 / a2 - (a1 / (2 a2))^2 = -D / (4 a2^2).
assert sp.simplify(a0 / a2 - (a1 / (2 * a2)) ** 2 + discriminant / (4 * a2 ** 2)) == 0
# min(tau_max, sqrt(a0 / a2)) for a2 > 0 (tau_max for a2 <= a0 / tau_max^2),
# written so that no argument of sqrt or of a division is negative or zero
# (casadi evaluates both branches of a choice).
_floor = sp.Piecewise((sp.Max(a2 * tau_max ** 2, a0), a0 > 0), (1, True))
#: The horizon of the goal: the meeting time (time_to_go) where a robot at
#: v_max can meet the target, else the least-lag time sqrt(a0 / a2), both
#: clipped to tau_max. A continuous function of (xi, v_t^R).
goal_horizon = sp.Piecewise(
    (0, a0 <= 0),
    (sp.Min(2 * a0 / sp.Piecewise((_denominator, _catchable), (1, True)), tau_max), _catchable),
    (tau_max * sp.sqrt(a0 / _floor), True),
)

# ------------------------------------------------------- the slow-walker blend
# A target slower than v_walk_min has no reliable walking direction; the
# desired heading is then the line of sight. A switch at v_walk_min moves the
# stand-off point by up to 2 d_stop in one step. No continuous heading can join
# the two (the walking direction turns once round as v_t^R turns once round
# near 0, the line of sight does not), but the stand-off point can: it is the
# blend of the two stand-off points, with a weight that rises from 0 at
# v_walk_min (below it, the line of sight, as before) to 1 at 2 v_walk_min
# (v_walk_min > 0).

v_walk_min = sp.Symbol("v_walk_min", positive=True)
sigma_walk, sigma_sight = sp.symbols("sigma_walk sigma_sight", real=True)
walk_weight_symbol = sp.Symbol("w", nonnegative=True)
_speed = sp.sqrt(kin.vR[0] ** 2 + kin.vR[1] ** 2)
#: Weight of the walking direction: 0 up to v_walk_min, 1 from 2 v_walk_min,
#: linear between (Lipschitz in v_t^R with constant 1 / v_walk_min).
walking_weight = sp.Min(sp.Max(_speed / v_walk_min - 1, 0), 1)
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

# ----------------------------------------------------------- out of reach
# Where the point cannot be met (D < 0), the goal of the least-lag time lies
# beside the robot and passes it faster than the robot can follow; eq. (14),
# which brings the robot onto its goal along the desired heading sigma (eq. 12),
# then asks for a turn of up to pi within a few decimetres: omega saturates, the
# common factor scales v to a fraction of v_max, and the robot turns on the spot
# beside the person's path while they walk into the stop band. No point of the
# predicted path can be reached before the point aimed at gets there, so the
# desired heading cannot be had either: out of reach, the robot is brought onto
# the goal along its line of sight (as for a slow walker, the same law), by a
# weight that rises with how far out of reach the point is.

reach_width = sp.Symbol("reach_width", positive=True)
#: The slowest speed at which a robot leaving now can meet the point:
#: min over tau > 0 of |xi + v_t^R tau| / tau. For a point that comes closer
#: (xi . v_t^R < 0) the minimum is at tau = -|xi|^2 / (xi . v_t^R) and its square is
#: |v_t^R|^2 - (xi . v_t^R)^2 / |xi|^2, the point's speed across the line of sight;
#: for one that does not, the infimum is |v_t^R| (tau -> oo). With a0 = |xi|^2,
#: a1 = 2 xi . v_t^R and a2 = |v_t^R|^2 - v_max^2 of the meeting condition:
needed_speed_squared = a2 + v_max ** 2 - sp.Max(-a1 / 2, 0) ** 2 / sp.Max(a0, sp.Float(1e-300))
_ratio = sp.expand(((kin.xi + kin.vR * tau).T * (kin.xi + kin.vR * tau))[0] / tau ** 2)
_closest = -a0 / (a1 / 2)
assert sp.simplify(sp.diff(_ratio, tau).subs(tau, _closest)) == 0
assert sp.simplify(_ratio.subs(tau, _closest) - (a2 + v_max ** 2 - (a1 / 2) ** 2 / a0)) == 0
#: The point comes closer and the robot at v_max just meets it (needed speed v_max)
#: exactly where the meeting condition has its double root: needed^2 - v_max^2 = -D / (4 a0).
assert sp.simplify((a2 - (a1 / 2) ** 2 / a0) + discriminant / (4 * a0)) == 0
#: The speed needed against the speed planned, rho = v_need / v_max (<= 1: the point can be
#: met), and the weight of the line of sight in the desired heading: 1 wherever the point
#: cannot be met (rho >= 1), 0 where it can be met at (1 - reach_width) v_max, linear
#: between. Continuous in (xi, v_t^R), and Lipschitz in v_need with 1 / (reach_width v_max):
#: near the arrival v_need is the point's speed across a line of sight a few decimetres long,
#: which the estimate's noise turns by some degrees per step, and a band of 2 % of v_max
#: (rising from rho = 1 to 1.02) turned the desired heading by up to pi within a step or two,
#: back and forth (1200 rad/s of omega per m/s of estimated velocity, circle walker, IMM).
#: Ending at rho = 1, a band of 10 % keeps the line of sight in full wherever the point is out of
#: reach, which is what catches the circle walker (a band from rho = 1 to 1.1 loses it).
reach_ratio = sp.sqrt(sp.Max(needed_speed_squared, 0)) / v_max
reach_weight = sp.Min(sp.Max((reach_ratio - 1) / reach_width + 1, 0), 1)

# ------------------------------------------------------------ near the arrival
# The out-of-reach heading is for the arrival, not for the whole approach. Far
# from the point (several stand-off distances), a person who cannot be met at
# v_plan is often only just out of reach (the robot drives at v_max > v_plan)
# and only for a while (a recorded person walks at 1.25 m/s for 0.8 s, then
# slows to 0.9 m/s): there the line of sight leads the robot away from the side
# it must arrive from, and when the point comes within reach the desired heading
# swings back by up to pi within a few samples. Near the point eq. (14) has no
# distance left to turn in, and the line of sight is what brings the robot onto
# it. So the weight counts in full within the stand-off distance d of the point
# and fades linearly to 0 at 2 d: continuous in (xi, v_t^R) still.

#: 1 where the point is within d_stop of the robot, 0 beyond 2 d_stop, linear between.
nearness = sp.Min(sp.Max(2 - sp.sqrt(kin.xi[0] ** 2 + kin.xi[1] ** 2) / d_standoff, 0), 1)
#: The weight of the line of sight in the desired heading: out of reach (reach_weight), near the arrival.
out_of_reach_weight = reach_weight * nearness

# ----------------------------------------------------- onto the point at the arrival
# Near the arrival the heading at the point is not what counts: once stopped the
# robot turns to face the person (the final turn), and the approach angle is where
# the robot stands, not how it is turned. Eq. (14) still asks for theta_e -> 0 there:
# where the point moves sideways (a person who changes direction in the last
# seconds) omega saturates, the common factor slows v, and the robot turns on the
# spot while the person walks into the stop band from the side. Within sight_radius
# of the point its line of sight can be the desired heading (as out of reach), the
# weight falling linearly to 0 at 2 sight_radius; sight_radius = 0 turns this off.

sight_radius = sp.Symbol("sight_radius", nonnegative=True)
reach_weight_symbol = sp.Symbol("w_reach", nonnegative=True)
_point_distance = sp.sqrt(kin.xi[0] ** 2 + kin.xi[1] ** 2)
#: 1 where the point is within sight_radius of the robot, 0 beyond 2 sight_radius, linear
#: between; 0 everywhere for sight_radius = 0 (the divisor guarded: casadi evaluates both branches).
arrival_nearness = sp.Piecewise(
    (0, sight_radius <= 0),
    (sp.Min(sp.Max(2 - _point_distance / sp.Max(sight_radius, sp.Float(1e-12)), 0), 1), True))
#: The weight of the line of sight in the desired heading: the out-of-reach weight, or near
#: the arrival the arrival's, whichever is larger (in [0, 1], continuous in xi).
arrival_sight_weight = sp.Max(reach_weight_symbol, arrival_nearness)

# ------------------------------------------------------------ around the person
# The stand-off point lies on the ray from the person along their walking
# direction turned by beta (eq. 12). A robot on the other side of the person
# (behind a person to be met head-on, in front of one to be met from behind)
# that drives at it along eq. (14) passes the person within the stop band, whose
# edge is only e_switch + v_max T beyond d: the stop latches there, at the
# wrong angle (beta = pi, 0.4 m/s: 69 deg off). Eq. (14) converges onto the line
# through its goal along the desired heading; it does not keep clear of a point
# beside that line. The goal is therefore led round the person. With phi the
# angle at the person from the arrival ray to the robot, the goal is the point
# detour_lead closer to the ray than the robot (on the ray within detour_lead of
# it), at the distance rho from the person, with the desired heading turned from
# the ray's (inwards, eq. 12) to the tangent of the circle round the person, in
# the sense that leads to the ray, as |phi| grows from detour_lead to
# 2 detour_lead: the robot circles the person and comes in along the ray. rho is
# d within the inner cone |phi| <= detour_inner (the stand-off point itself) and
# rises to R = 2 d at |phi| = detour_outer. All of it acts near the person only (in
# full within R of them, none beyond 3 R), where there is no distance left to align
# in: far away the robot has room to turn onto the ray, and a recorded person walking
# towards it is met as before. And it acts only for a person walking at
# 2 v_walk_min or faster (w = 1), fading in from 1.5 v_walk_min (w = 1/2): the
# walking direction of a person who stands and shifts is noise. Both ramps are gentle, so that the goal moves
# little for a small change of the estimate. In the robot's frame now: for a
# robot driving straight to the predicted point, its path relative to the
# person is the straight line from where it is now to that point, so the
# geometry of the person's frame now is the one that counts. Continuous in
# (xi, sigma) but at phi = pi, the robot straight opposite, where the side to go
# round is chosen.

#: The lead of the goal round the person, the inner cone and where rho reaches R, rad.
detour_lead = sp.pi / 4
detour_inner = sp.Rational(3, 10) * detour_lead
detour_outer = sp.Rational(3, 2) * detour_lead
#: Half the width of the sector straight opposite the ray where the two ways round are blended, rad.
detour_tie = sp.pi / 16
#: The angle at the person from the arrival ray (sigma_walk + pi) to the robot (sigma_sight + pi).
detour_phi = sp.atan2(sp.sin(sigma_sight - sigma_walk), sp.cos(sigma_sight - sigma_walk))
_orbit = 2 * d_standoff
_near = sp.Min(sp.Max((3 - sp.sqrt(kin.xi[0] ** 2 + kin.xi[1] ** 2) / _orbit) / 2, 0), 1)

# Where it is needed: the straight path from the robot to the ray's point at R = 2 d, the
# circle the robot is to come in from. In the person's frame now the robot is at -xi and
# that point at -R u (u the walking direction's unit vector); c, the path's closest
# distance from the person, is R (its end) wherever the robot is on the arrival side of
# the line through the point across the ray, and less beyond it: at phi from the ray, far
# away, R sin(phi); on the circle itself, R cos(phi / 2). A path that cuts inside R leaves
# eq. (14) no room to come onto the ray before the stop band (whose edge is a few
# centimetres inside d): a path to the stand-off point itself, judged against d, releases
# the robot at about a right angle to the ray, and with the camera it arrives 17-25 deg
# off (beta = pi, 0.4-0.6 m/s). The detour's weight rises continuously from 0 where c = R
# to 1 where c = detour_clear R, in R^2 - c^2 (exactly 0 on the arrival side, where the
# path's closest point is its end). It does not act for a robot that closes from beside
# or ahead of the ray's line across (a person at 1.2 m/s met at beta = 1: 10 of 10).
#: The closest distance, in units of R, from which the detour acts in full.
detour_clear = sp.Rational(9, 10)
_u_walk = sp.Matrix([sp.cos(sigma_walk), sp.sin(sigma_walk)])
_path = kin.xi - _orbit * _u_walk  # from the robot to the ray's point at R (in F_R)
_path_sq = (_path.T * _path)[0]
_ahead = sp.Max(_orbit * (_orbit - (_u_walk.T * kin.xi)[0]), 0)  # -S.(R - S), S the point from the person
_t_closest = sp.Min(_ahead / sp.Max(_path_sq, sp.Float(1e-300)), 1)  # along the path from its end
#: R^2 - c^2: how far inside R (squared) the straight path to the ray's point at R comes, m^2.
detour_shortfall = 2 * _t_closest * _ahead - _t_closest ** 2 * _path_sq
#: The weight of the detour by the straight path's clearance: 0 where c = R, 1 from c = detour_clear R.
detour_need = sp.Min(detour_shortfall / ((1 - detour_clear ** 2) * _orbit ** 2), 1)
_near_person = _near * detour_need
_to_go = sp.Symbol("a", nonnegative=True)  # the angle from the robot to the ray, one way round


def _way_round(side, a):
    """The goal and the turn of its heading going round on ``side`` (+1: towards the ray
    with phi decreasing), the robot ``a`` (>= 0) from the ray that way."""
    angle = side * sp.Max(a - detour_lead, 0) * _near_person  # the goal's angle from the ray: detour_lead less than the robot's
    radius = d_standoff + (_orbit - d_standoff) * _near_person * sp.Min(
        sp.Max(a - detour_inner, 0) / (detour_outer - detour_inner), 1)  # d in the cone, up to R near the person
    turn = angle + side * sp.pi / 2 * sp.Min(sp.Max(a - detour_lead, 0) / detour_lead, 1) * _near_person
    direction = sigma_walk + sp.pi + angle  # from the person to the goal
    return kin.xi + radius * sp.Matrix([sp.cos(direction), sp.sin(direction)]), turn


# Each way round is continuous in its own angle a; phi = pi, straight opposite, is where
# the two ways meet: there the goal is their blend, by the weight of the way with phi > 0
# rising from 0 at phi = -(pi - detour_tie) to 1 at phi = pi - detour_tie through pi.
_opposite = sp.atan2(sp.sin(detour_phi - sp.pi), sp.cos(detour_phi - sp.pi))  # 0 straight opposite
detour_side = sp.Min(sp.Max((detour_tie - _opposite) / (2 * detour_tie), 0), 1)
_plus, _turn_plus = _way_round(1, sp.Piecewise((detour_phi, detour_phi >= 0), (detour_phi + 2 * sp.pi, True)))
_minus, _turn_minus = _way_round(-1, sp.Piecewise((-detour_phi, detour_phi <= 0), (2 * sp.pi - detour_phi, True)))
_detour_point = detour_side * _plus + (1 - detour_side) * _minus
#: The turn of the desired heading from the ray's (sigma_walk): of each way, blended as directions.
_turn_round = sp.atan2(detour_side * sp.sin(_turn_plus) + (1 - detour_side) * sp.sin(_turn_minus),
                       detour_side * sp.cos(_turn_plus) + (1 - detour_side) * sp.cos(_turn_minus))

# The person kept in view. On the circle the tangent at the goal (pi/4 ahead) leaves the
# person pi/4 off the heading; but while the robot is still outside it, or the person walks
# on faster than it goes round, the tangent can point away from them, and a camera that
# cannot see that far round loses them (the track gate then stands the robot). The camera
# sees up to view_limit from the heading (camera.view_limit: pan limit + half the field of
# view - one frame's turn at omega_max; pi for the default, panning within +-170 deg with
# 30 deg of image beyond). Where the turned heading would leave the person more than
# detour_view_bend = view_limit / 2 off it, the heading is bent towards the line of sight, as
# a blend of directions by a weight rising in the cosine of that angle, from 0 at
# detour_view_bend, with the slope sqrt(2) / sin^2(detour_view_bend) in cos: to 1 at
# detour_view_full (3 pi/4 for view_limit = pi, 0.75-0.78 view_limit for any camera), times
# the detour's own weight. Blending directions by w turns the person's angle off the heading,
# to first order, by -w sin(angle); so at the bend's start the angle off the blended heading
# changes at 1 - sin(bend) dw/dangle = 1 - sqrt(2) < 0 per radian of the turned heading's,
# the same for every camera: it falls as soon as the bend acts, and (checked below over
# view_limit in (0, pi]) never exceeds detour_view_bend over the ramp, nor beyond it (heading
# at the person). Where the detour acts in full the person therefore stays within
# view_limit / 2 of the desired heading; the other half of the view is the margin for the
# robot's heading, which follows the desired one only at omega_max through eq. (14), and
# for the estimate's bearing. cos(detour_view_bend) is written by the half-angle formula,
# sqrt((1 + cos v) / 2) (cos(v / 2) >= 0 for v in (0, pi]), so that at view_limit = pi it
# is exactly 0 in floating point (cos(pi) = -1), as sin(pi / 2) is exactly 1: the weight is
# then -sqrt(2) cos(angle), the constant bend's (pi/2 to 3 pi/4), bit for bit.
#: The angle from the heading up to which the camera sees the person, rad (the controller's view_limit).
view_limit = sp.Symbol("view_limit", positive=True)
#: From where the heading is bent towards the person, and where it points at them, rad.
detour_view_bend = view_limit / 2
_cos_bend = sp.sqrt((1 + sp.cos(view_limit)) / 2)  # cos(detour_view_bend)
_bend_width = sp.sin(view_limit / 2) ** 2 / sp.sqrt(2)  # the ramp's width in cos: sin^2(detour_view_bend) / sqrt(2)
detour_view_full = sp.acos(_cos_bend - _bend_width)
assert detour_view_full.subs(view_limit, sp.pi) == sp.Rational(3, 4) * sp.pi
assert sp.simplify(_cos_bend.subs(view_limit, sp.pi)) == 0 and sp.simplify(_bend_width.subs(view_limit, sp.pi) - 1 / sp.sqrt(2)) == 0
_off = sigma_sight - sigma_walk - _turn_round  # the person's angle from the turned heading
_see = _near_person * sp.Min(sp.Max((_cos_bend - sp.cos(_off)) / _bend_width, 0), 1)
detour_turn = sp.atan2((1 - _see) * sp.sin(_turn_round) + _see * sp.sin(sigma_sight - sigma_walk),
                       (1 - _see) * sp.cos(_turn_round) + _see * sp.cos(sigma_sight - sigma_walk))


def _view_kept(limit, samples=4001):
    """The largest angle of the person off the bent heading (detour in full), over the
    turned heading's angle from detour_view_bend to pi, for view_limit = limit."""
    cos_bend, width = (float(q.subs(view_limit, limit)) for q in (_cos_bend, _bend_width))
    worst = 0.0
    for i in range(samples):
        angle = limit / 2 + (math.pi - limit / 2) * i / (samples - 1)
        w = min(max((cos_bend - math.cos(angle)) / width, 0.0), 1.0)
        worst = max(worst, abs(math.atan2((1 - w) * math.sin(angle), (1 - w) * math.cos(angle) + w)))
    return worst


for _limit in (0.05, 0.3, 0.69, 1.0, 1.5, 2.0, 2.5, 3.0, math.pi):
    assert _view_kept(_limit) <= _limit / 2 + 1e-12
_sight_point = kin.xi - d_standoff * sp.Matrix([sp.cos(sigma_sight), sp.sin(sigma_sight)])
#: The goal led round the person (in full from w = 1, none up to w = 1/2), blended with the
#: line of sight's stand-off point as blended_standoff_point blends (weight w of the walking direction).
_u = sp.Min(sp.Max(2 * walk_weight_symbol - 1, 0), 1)
_walk_point = kin.xi - d_standoff * sp.Matrix([sp.cos(sigma_walk), sp.sin(sigma_walk)])
_detour_blend = walk_weight_symbol * (_u * _detour_point + (1 - _u) * _walk_point) + (1 - walk_weight_symbol) * _sight_point
# Where the detour does not act (near the person, the straight path clear) the point, its heading
# and the turn are blended_standoff_point's exactly, not their equal up to rounding.
_idle = _near_person <= 0
detour_standoff_point = sp.Matrix([sp.Piecewise((b, _idle), (r, True))
                                   for b, r in zip(blended_standoff_point, _detour_blend)])
#: Its desired heading (eq. 12 turned): the blend's, with the walking direction's heading turned by detour_turn.
detour_heading = sp.Piecewise((blended_heading, _idle), (blended_heading.subs(sigma_walk, sigma_walk + detour_turn), True))
detour_turn = sp.Piecewise((0, _idle), (detour_turn, True))
# Within detour_lead of the ray both ways agree (so the side's weight need not be 0 or 1 there).
for _a in (sp.Rational(1, 10) * detour_inner, sp.Rational(9, 10) * detour_lead):
    _both = [w.subs(_to_go, _a) for w in (_way_round(1, _to_go)[0] - _way_round(-1, _to_go)[0])]
    assert [sp.simplify(q) for q in _both] == [0, 0]
    assert _way_round(1, _to_go)[1].subs(_to_go, _a) == _way_round(-1, _to_go)[1].subs(_to_go, _a) == 0
# In the inner cone the detour is the blended stand-off point of before, with its heading, where it acts too.
_cone = {sigma_sight: sigma_walk + sp.Rational(1, 10) * detour_inner}
assert sp.simplify((_detour_blend - blended_standoff_point).subs(_cone)) == sp.zeros(2, 1)
# Beyond 2 detour_lead (and short of the tie) the heading is the tangent: a right angle from inwards.
# (evaluated numerically: substituting into the Piecewise and its Min/Max takes seconds)
_turn_at = sp.lambdify((sigma_walk, sigma_sight, kin.xi[0], kin.xi[1], d_standoff, view_limit), detour_turn, "math")
for _sw in (1 / 3, -2.0):
    _far = _turn_at(_sw, _sw + 2.5 * float(detour_lead), 0.3, 0.4, 1.0, math.pi) - 1.5 * float(detour_lead) - math.pi / 2
    assert abs(complex(math.cos(_far), math.sin(_far)) - 1) < 1e-12
