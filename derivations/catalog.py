"""The functions generated for the runtime: what each computes, from which
derivation, with its inputs and outputs named and given units.

Every output is a sympy expression from the derivation modules; nothing is
written here but the wiring.
"""

from dataclasses import dataclass

import sympy as sp

from . import approach, baselines, control, error_system, estimation, kinematics, lyapunov, prediction
from .error_system import omega_star, u1, u2
from .symbols import (
    alpha, beta, dt, e, k1, k2, omega, omega_max, sigma, tau, theta, theta_e,
    v, v_max, v_tx, v_ty, vR1, vR2, vt_norm, x, x_t, xi1, xi2, xs1, xs2, y, y_t,
)
from .symbols import T as T_sym


@dataclass(frozen=True)
class Port:
    name: str
    expr: sp.Expr  # a symbol for an input, an expression for an output
    unit: str
    doc: str = ""


@dataclass(frozen=True)
class Spec:
    name: str
    equations: str
    doc: str
    inputs: tuple
    outputs: tuple
    #: Build with common subexpressions shared (sympy's cse): for an expression that
    #: nests a subexpression many times over (a fixed-point iteration), whose
    #: printed form would repeat it in full at every use.
    shared: bool = False


def _p(name, expr, unit, doc=""):
    return Port(name, sp.sympify(expr), unit, doc)


POSE = (_p("x", x, "m"), _p("y", y, "m"), _p("theta", theta, "rad"))
COMMAND = (_p("v", v, "m/s"), _p("omega", omega, "rad/s"))
TARGET_WORLD = (_p("x_t", x_t, "m"), _p("y_t", y_t, "m"), _p("v_tx", v_tx, "m/s"), _p("v_ty", v_ty, "m/s"))
RELATIVE = (_p("xi1", xi1, "m"), _p("xi2", xi2, "m"), _p("vtx_R", vR1, "m/s"), _p("vty_R", vR2, "m/s"))
ERRORS = (_p("e", e, "m"), _p("alpha", alpha, "rad"), _p("theta_e", theta_e, "rad"))
GAINS = (_p("k1", k1, "1/s"), _p("k2", k2, "1/s"))
SPEED = _p("vt_norm", vt_norm, "m/s", "|v_t^R|, taken as a number in the gain 1 + |v_t^R| cos^2 sigma")


def _rates(rates, names, unit_of):
    return tuple(_p("d_" + k, rates[k], unit_of[k]) for k in names)


_ERR_RATE_UNITS = {"e": "m/s", "alpha": "rad/s", "theta_e": "rad/s", "sigma": "rad/s"}


def _estimator_rates(rates):
    """Outputs named after the estimator state of eq. (7), in its order
    [v_tx^R, v_ty^R, xi1, xi2] (not the order of the RELATIVE inputs)."""
    names = {"v_tx^R": ("vtx_R", "m/s^2"), "v_ty^R": ("vty_R", "m/s^2"), "xi_1": ("xi1", "m/s"), "xi_2": ("xi2", "m/s")}
    ports = (names[str(s)] for s in kinematics.estimator_state)
    return tuple(_p("d_" + name, rate, unit) for (name, unit), rate in zip(ports, rates))

SPECS = (
    Spec("relative_state", "(3), (5)",
         "The target's position and velocity in the robot frame F_R.",
         POSE + TARGET_WORLD,
         (_p("xi1", kinematics.relative_position[0], "m"), _p("xi2", kinematics.relative_position[1], "m"),
          _p("vtx_R", kinematics.relative_velocity[0], "m/s"), _p("vty_R", kinematics.relative_velocity[1], "m/s"))),
    Spec("relative_dynamics", "(7), derived",
         "Rates of the estimator state [v_tx^R, v_ty^R, xi1, xi2] for a target of constant world velocity.",
         RELATIVE + COMMAND,
         _estimator_rates(kinematics.relative_dynamics)),
    Spec("relative_dynamics_paper", "(7), as printed",
         "Rates of the estimator state with the target velocity constant in F_R (the paper's model).",
         RELATIVE + COMMAND,
         _estimator_rates(kinematics.paper_relative_dynamics)),
    Spec("predict_goal", "(8), derived",
         "The target's position after the horizon tau = n T, in the current F_R.",
         RELATIVE + (_p("tau", tau, "s"),),
         (_p("xs1", prediction.predicted_target[0], "m"), _p("xs2", prediction.predicted_target[1], "m"))),
    Spec("predict_goal_paper", "(8), as printed",
         "The paper's prediction xi + xi_dot n T, with xi_dot from eq. (6).",
         RELATIVE + COMMAND + (_p("tau", tau, "s"),),
         (_p("xs1", prediction.paper_predicted_target[0], "m"), _p("xs2", prediction.paper_predicted_target[1], "m"))),
    Spec("standoff_point", "(8), (12), stand-off",
         "The point at distance d_stop from the target, against the desired heading sigma: where the "
         "robot stands when it faces the target from the specified angle.",
         (RELATIVE[0], RELATIVE[1], _p("sigma", sigma, "rad"), _p("d_stop", prediction.d_standoff, "m")),
         (_p("s1", prediction.standoff_point[0], "m"), _p("s2", prediction.standoff_point[1], "m"))),
    Spec("error_coordinates", "(10)-(12)",
         "Error coordinates with consistent labels: alpha is the bearing of the goal, theta_e = alpha - sigma.",
         (_p("xs1", xs1, "m"), _p("xs2", xs2, "m"), RELATIVE[2], RELATIVE[3], _p("beta", beta, "rad")),
         tuple(_p(k, error_system.error_coordinates[k], "m" if k == "e" else "rad")
               for k in ("e", "alpha", "theta_e", "sigma"))
         + (_p("vt_norm", error_system.target_speed, "m/s"),)),
    Spec("error_coordinates_paper", "(10)-(12), paper's labels",
         "Error coordinates as labelled in the paper: theta_e is the bearing, alpha = theta_e - sigma.",
         (_p("xs1", xs1, "m"), _p("xs2", xs2, "m"), RELATIVE[2], RELATIVE[3], _p("beta", beta, "rad")),
         tuple(_p(k, error_system.paper_error_coordinates[k], "m" if k == "e" else "rad")
               for k in ("e", "alpha", "theta_e", "sigma"))
         + (_p("vt_norm", error_system.target_speed, "m/s"),)),
    Spec("control_law", "(14)",
         "The interception law, unsaturated, in the sinc form that is finite at alpha = 0.",
         ERRORS + (_p("sigma", sigma, "rad"), SPEED) + GAINS,
         (_p("v", control.law["v"], "m/s"), _p("omega", control.law["omega"], "rad/s"))),
    Spec("switch_law", "switch law after (15)",
         "omega = k1 (1 + |v_t^R| cos^2 sigma) alpha: turns the robot to face the point at bearing alpha.",
         (_p("alpha", alpha, "rad"), _p("sigma", sigma, "rad"), SPEED, GAINS[0]),
         (_p("omega", control.switch_law["omega"], "rad/s"),)),
    Spec("saturate", "saturation (common factor)",
         "Scales (v, omega) by lambda in (0, 1] so that |v| <= v_max and |omega| <= omega_max.",
         COMMAND + (_p("v_max", v_max, "m/s"), _p("omega_max", omega_max, "rad/s")),
         (_p("v_sat", control.saturated["v"], "m/s"), _p("omega_sat", control.saturated["omega"], "rad/s"),
          _p("lambda", control.saturation_factor, "1"))),
    Spec("open_loop", "(13)",
         "The open-loop error system for a fixed goal (singular at e = 0), with the rate of sigma.",
         ERRORS + COMMAND,
         _rates(error_system.fixed_goal_rates, ("e", "alpha", "theta_e", "sigma"), _ERR_RATE_UNITS)),
    Spec("moving_goal_terms", "(13), moving goal",
         "What a goal moving with velocity (u1, u2) in F_R and turning at omega_star adds to eq. (13).",
         ERRORS + (_p("u1", u1, "m/s"), _p("u2", u2, "m/s"), _p("omega_star", omega_star, "rad/s")),
         _rates(error_system.moving_goal_extra, ("e", "alpha", "theta_e"), _ERR_RATE_UNITS)
         + (_p("d_V", lyapunov.moving_goal_extra, "m^2/s"),)),
    Spec("closed_loop", "(15)",
         "The closed-loop error system, eq. (13) closed by eq. (14), for a fixed goal.",
         ERRORS + (_p("sigma", sigma, "rad"), SPEED) + GAINS,
         _rates(control.closed_loop_rates, ("e", "alpha", "theta_e"), _ERR_RATE_UNITS)),
    Spec("lyapunov", "(17), (18)",
         "V and its rate along eq. (13) for given commands (singular at e = 0).",
         ERRORS + COMMAND,
         (_p("V", lyapunov.V, "m^2"), _p("V_dot", lyapunov.V_dot_open_loop, "m^2/s"))),
    Spec("lyapunov_closed_loop", "(17), (18)",
         "V and its rate along the closed loop (15): -k1 (1 + |v_t^R| cos^2 sigma) e^2 cos^2 alpha - k2 alpha^2.",
         ERRORS + (_p("sigma", sigma, "rad"), SPEED) + GAINS,
         (_p("V", lyapunov.V, "m^2"), _p("V_dot", lyapunov.V_dot_claimed, "m^2/s"))),
    Spec("unicycle_step", "(9), exact",
         "The pose after dt at constant (v, omega): the exact solution of eq. (9).",
         POSE + COMMAND + (_p("dt", dt, "s"),),
         tuple(_p(p.name + "_next", kinematics.unicycle_step[i], p.unit) for i, p in enumerate(POSE))),
    Spec("approach_angle_error", "approach geometry of (12)",
         "The angle at the target between its walking direction turned by beta and the line to the robot.",
         (POSE[0], POSE[1]) + TARGET_WORLD + (_p("beta", beta, "rad"),),
         (_p("error", approach.approach_angle_error, "rad"),)),
)

# ---------------------------------------------------------------- estimation
#: The estimator state in the order of eq. (7).
EKF_STATE = (_p("vtx_R", vR1, "m/s"), _p("vty_R", vR2, "m/s"), _p("xi1", xi1, "m"), _p("xi2", xi2, "m"))
_PERIOD = _p("T", T_sym, "s")
_DIVIDE = {("m/s", "m/s"): "1", ("m", "m"): "1", ("m", "m/s"): "s", ("m/s", "m"): "1/s",
           ("rad", "m"): "rad/m", ("rad", "m/s"): "rad s/m"}
_MULTIPLY = {("m/s", "m/s"): "m^2/s^2", ("m/s", "m"): "m^2/s", ("m", "m/s"): "m^2/s", ("m", "m"): "m^2"}


def _matrix_ports(prefix, matrix, units):
    """One port per entry, named prefix + row + column, units from ``units(i, j)``."""
    return tuple(_p(f"{prefix}{i}{j}", matrix[i, j], units(i, j))
                 for i in range(matrix.rows) for j in range(matrix.cols))


def _state_jacobian(matrix, out_units):
    return _matrix_ports("F" if matrix.rows == 4 else "H", matrix,
                         lambda i, j: _DIVIDE[(out_units[i], EKF_STATE[j].unit)])


_S_UNITS = [p.unit for p in EKF_STATE]
_NEXT = tuple(p.name + "_next" for p in EKF_STATE)
_RB_UNITS = ["m", "rad"]
_DEPTH = _p("depth", estimation.depth, "m")
_BEARING = _p("bearing", estimation.bearing_m, "rad")

SPECS = SPECS + (
    Spec("relative_step", "(7), derived, exact over T",
         "The estimator state [v_tx^R, v_ty^R, xi1, xi2] after T at constant (v, omega): the exact "
         "solution of the derived eq. (7) (matrix exponential), finite at omega = 0.",
         EKF_STATE + COMMAND + (_PERIOD,),
         tuple(_p(_NEXT[i], estimation.step[i], _S_UNITS[i]) for i in range(4))),
    Spec("relative_step_paper", "(7) as printed, exact over T",
         "The estimator state after T with the paper's eq. (7): the velocity in F_R held constant.",
         EKF_STATE + COMMAND + (_PERIOD,),
         tuple(_p(_NEXT[i], estimation.paper_step[i], _S_UNITS[i]) for i in range(4))),
    Spec("relative_step_jacobian", "(7), derived, exact over T",
         "The Jacobian F = d s_next / d s of relative_step (row-major), the EKF's transition matrix.",
         EKF_STATE + COMMAND + (_PERIOD,),
         _state_jacobian(estimation.step_jacobian, _S_UNITS)),
    Spec("relative_step_jacobian_paper", "(7) as printed, exact over T",
         "The Jacobian F = d s_next / d s of relative_step_paper (row-major).",
         EKF_STATE + COMMAND + (_PERIOD,),
         _state_jacobian(estimation.paper_step_jacobian, _S_UNITS)),
    Spec("process_noise", "(7), noise term",
         "Q over T for a person whose world acceleration is white with intensity q per axis, in F_R "
         "(row-major; independent of the robot's motion).",
         (_PERIOD, _p("q", estimation.q, "m^2/s^3", "acceleration noise intensity per axis")),
         _matrix_ports("Q", estimation.process_noise, lambda i, j: _MULTIPLY[(_S_UNITS[i], _S_UNITS[j])])),
    Spec("measure_position", "(7), measurement",
         "The paper's measurement: the target's position (xi1, xi2) in F_R.",
         EKF_STATE,
         (_p("h_xi1", estimation.position_measurement[0], "m"), _p("h_xi2", estimation.position_measurement[1], "m"))),
    Spec("measure_position_jacobian", "(7), measurement",
         "The Jacobian H of measure_position (2x4, row-major).",
         EKF_STATE,
         _state_jacobian(estimation.position_measurement_jacobian, ["m", "m"])),
    Spec("measure_range_bearing", "(10), (11) at the target",
         "The camera's measurement: depth (range) and bearing of the target in F_R.",
         EKF_STATE,
         (_p("h_depth", estimation.range_bearing_measurement[0], "m"),
          _p("h_bearing", estimation.range_bearing_measurement[1], "rad"))),
    Spec("measure_range_bearing_jacobian", "(10), (11) at the target",
         "The Jacobian H of measure_range_bearing (2x4, row-major; singular at the robot's centre).",
         EKF_STATE,
         _state_jacobian(estimation.range_bearing_measurement_jacobian, _RB_UNITS)),
    Spec("range_bearing_variance", "camera noise model",
         "Variances of depth and bearing: sigma_d^2 = sigma_d0^2 + (c_d d)^2, sigma_b^2.",
         (_DEPTH, _p("sigma_d0", estimation.sigma_d0, "m"), _p("c_d", estimation.c_d, "1"),
          _p("sigma_b", estimation.sigma_b, "rad")),
         (_p("var_depth", estimation.range_bearing_variance[0], "m^2"),
          _p("var_bearing", estimation.range_bearing_variance[1], "rad^2"))),
    Spec("range_bearing_residual", "camera innovation",
         "Measured minus predicted (depth, bearing), the bearing difference wrapped to (-pi, pi].",
         (_p("z_depth", estimation.z_d, "m"), _p("z_bearing", estimation.z_b, "rad"),
          _p("h_depth", estimation.h_d, "m"), _p("h_bearing", estimation.h_b, "rad")),
         (_p("d_depth", estimation.range_bearing_residual[0], "m"),
          _p("d_bearing", estimation.range_bearing_residual[1], "rad"))),
    Spec("range_bearing_position", "inverse of (10), (11)",
         "The point at (depth, bearing) in F_R and its covariance J diag(var_depth, var_bearing) J^T.",
         (_DEPTH, _BEARING, _p("var_depth", estimation.var_d, "m^2"), _p("var_bearing", estimation.var_b, "rad^2")),
         (_p("xi1", estimation.range_bearing_position[0], "m"), _p("xi2", estimation.range_bearing_position[1], "m"),
          _p("P11", estimation.range_bearing_position_covariance[0, 0], "m^2"),
          _p("P12", estimation.range_bearing_position_covariance[0, 1], "m^2"),
          _p("P22", estimation.range_bearing_position_covariance[1, 1], "m^2"))),
    Spec("position_deviation", "track management",
         "sigma_pos: the square root of the largest eigenvalue of a position covariance.",
         (_p("P11", estimation.p11, "m^2"), _p("P12", estimation.p12, "m^2"), _p("P22", estimation.p22, "m^2")),
         (_p("sigma_pos", estimation.position_deviation, "m"),)),
    Spec("time_to_go", "(8), horizon",
         "The time at which a robot at v_max meets the target: the smallest tau >= 0 with "
         "|xi + v_t^R tau| = v_max tau, clipped to tau_max; tau_max when there is none.",
         RELATIVE + (_p("v_max", v_max, "m/s"), _p("tau_max", prediction.tau_max, "s")),
         (_p("tau", prediction.time_to_go, "s"),)),
    Spec("goal_horizon", "(8), horizon",
         "The horizon of the goal: the meeting time of time_to_go where a robot at v_max can meet the "
         "target, else the least-lag time sqrt(a0 / a2) (the minimiser of f(tau) / tau, equal to the "
         "meeting time where that ceases to exist), clipped to tau_max: continuous in the estimate.",
         RELATIVE + (_p("v_max", v_max, "m/s"), _p("tau_max", prediction.tau_max, "s")),
         (_p("tau", prediction.goal_horizon, "s"),)),
    Spec("walking_weight", "(12), slow walker",
         "Weight of the walking direction in the desired heading: 0 up to v_walk_min, 1 from "
         "2 v_walk_min, linear between.",
         (RELATIVE[2], RELATIVE[3], _p("v_walk_min", prediction.v_walk_min, "m/s")),
         (_p("w", prediction.walking_weight, "1"),)),
    Spec("blended_standoff_point", "(8), (12), slow walker",
         "The stand-off point blended between the walking direction (weight w) and the line of sight, "
         "and the desired heading of the blend.",
         (RELATIVE[0], RELATIVE[1], _p("sigma_walk", prediction.sigma_walk, "rad"),
          _p("sigma_sight", prediction.sigma_sight, "rad"), _p("w", prediction.walk_weight_symbol, "1"),
          _p("d_stop", prediction.d_standoff, "m")),
         (_p("s1", prediction.blended_standoff_point[0], "m"), _p("s2", prediction.blended_standoff_point[1], "m"),
          _p("sigma", prediction.blended_heading, "rad"))),
    Spec("detour_standoff_point", "(8), (12), around the person",
         "The stand-off point led round the person (near the person, on the circle of radius 2 d, "
         "pi/4 closer to the arrival ray than the robot, where the straight path to the ray's point "
         "at 2 d would cut inside that circle; the heading bent towards the person where it would "
         "leave them more than view_limit / 2 off, pointing at them from about 3/4 view_limit: "
         "3 pi/4 for view_limit = pi), blended with the line "
         "of sight's as blended_standoff_point; the desired heading of the blend, and the turn of the "
         "walking direction's heading towards the circle's tangent.",
         (RELATIVE[0], RELATIVE[1], _p("sigma_walk", prediction.sigma_walk, "rad"),
          _p("sigma_sight", prediction.sigma_sight, "rad"), _p("w", prediction.walk_weight_symbol, "1"),
          _p("d_stop", prediction.d_standoff, "m"), _p("view_limit", prediction.view_limit, "rad")),
         (_p("s1", prediction.detour_standoff_point[0], "m"), _p("s2", prediction.detour_standoff_point[1], "m"),
          _p("sigma", prediction.detour_heading, "rad"), _p("turn", prediction.detour_turn, "rad")), shared=True),
    Spec("reach_weight", "(8), (12), out of reach",
         "Weight of the line of sight in the desired heading where the point cannot be met: 1 where "
         "the speed needed to meet it (min over tau of |xi + v_t^R tau| / tau) is at least v_max, "
         "0 where it is at most (1 - reach_width) v_max, linear between.",
         RELATIVE + (_p("v_max", v_max, "m/s"), _p("reach_width", prediction.reach_width, "1")),
         (_p("w_reach", prediction.reach_weight, "1"),)),
    Spec("out_of_reach_weight", "(8), (12), out of reach",
         "reach_weight near the arrival only: times 1 where the point is within d_stop of the robot, "
         "falling linearly to 0 where it is 2 d_stop away.",
         RELATIVE + (_p("v_max", v_max, "m/s"), _p("reach_width", prediction.reach_width, "1"),
                     _p("d_stop", prediction.d_standoff, "m")),
         (_p("w_reach", prediction.out_of_reach_weight, "1"),)),
    Spec("arrival_sight_weight", "(8), (12), at the arrival",
         "Weight of the line of sight in the desired heading: the out-of-reach weight w_reach, or "
         "where the point is within sight_radius of the robot 1, falling linearly to 0 where it is "
         "2 sight_radius away, whichever is larger; sight_radius = 0: w_reach.",
         (RELATIVE[0], RELATIVE[1], _p("w_reach", prediction.reach_weight_symbol, "1"),
          _p("sight_radius", prediction.sight_radius, "m")),
         (_p("w_sight", prediction.arrival_sight_weight, "1"),)),
    Spec("world_point", "(2)",
         "A point given in F_R (the robot at pose x, y, theta) in F_W.",
         POSE + (RELATIVE[0], RELATIVE[1]),
         (_p("x_w", kinematics.frame_change[0], "m"), _p("y_w", kinematics.frame_change[1], "m"))),
    Spec("wrap_angle", "angles",
         "An angle wrapped to (-pi, pi].",
         (_p("angle", estimation.angle, "rad"),),
         (_p("wrapped", estimation.wrapped_angle, "rad"),)),
    Spec("pursuit_law", "baseline: pure pursuit",
         "Velocity pursuit: omega = k2 alpha onto the line of sight, v = v_max max(cos alpha, 0).",
         (_p("alpha", alpha, "rad"), _p("v_max", v_max, "m/s"), GAINS[1]),
         (_p("v", baselines.pursuit["v"], "m/s"), _p("omega", baselines.pursuit["omega"], "rad/s"))),
    Spec("png_law", "baseline: proportional navigation",
         "omega = N lambda_dot, lambda_dot = (xi1 vty_R - xi2 (vtx_R - v)) / |xi|^2, the line-of-sight rate in F_W.",
         RELATIVE + (_p("v", v, "m/s"), _p("N", baselines.N_nav, "1")),
         (_p("omega", baselines.png["omega"], "rad/s"), _p("los_rate", baselines.los_rate, "rad/s"))),
    Spec("impact_angle_law", "baseline: impact-angle guidance",
         "Ryoo, Cho, Tahk (2005): omega = (6 alpha - 2 sigma) / t_go, t_go = max(e / v_max, T); "
         "v = v_max max(cos alpha, 0).",
         (_p("e", e, "m"), _p("alpha", alpha, "rad"), _p("sigma", sigma, "rad"), _p("v_max", v_max, "m/s"),
          _p("T", T_sym, "s")),
         (_p("v", baselines.impact_angle["v"], "m/s"), _p("omega", baselines.impact_angle["omega"], "rad/s"))),
)

BY_NAME = {s.name: s for s in SPECS}

# ---------------------------------------------------------------- the turning walker
from . import turning  # noqa: E402  (appended after the constant-velocity catalog)

TURN_STATE = EKF_STATE + (_p("omega_t", turning.omega_t, "rad/s", "the person's turn rate, positive to the left"),)
_T_UNITS = [p.unit for p in TURN_STATE]
_T_NEXT = tuple(p.name + "_next" for p in TURN_STATE)
_T_DIVIDE = {**_DIVIDE, ("m/s", "rad/s"): "m", ("m", "rad/s"): "m s", ("rad/s", "m/s"): "rad/m",
             ("rad/s", "m"): "rad/(m s)", ("rad/s", "rad/s"): "1", ("rad", "rad/s"): "s"}
_T_MULTIPLY = {**_MULTIPLY, ("rad/s", "rad/s"): "rad^2/s^2", ("m/s", "rad/s"): "m rad/s^2",
               ("rad/s", "m/s"): "m rad/s^2", ("m", "rad/s"): "m rad/s", ("rad/s", "m"): "m rad/s"}
_TURN_RATE_UNITS = ["m/s^2", "m/s^2", "m/s", "m/s", "rad/s^2"]


def _turn_jacobian(prefix, matrix, out_units):
    return _matrix_ports(prefix, matrix, lambda i, j: _T_DIVIDE[(out_units[i], _T_UNITS[j])])


SPECS = SPECS + (
    Spec("turn_relative_dynamics", "(7) for a turning walker, derived",
         "Rates of [v_tx^R, v_ty^R, xi1, xi2, omega_t] for a person whose world velocity turns at omega_t "
         "(coordinated turn) and a robot on eq. (9).",
         TURN_STATE + COMMAND,
         tuple(_p("d_" + p.name, turning.relative_dynamics[i], _TURN_RATE_UNITS[i]) for i, p in enumerate(TURN_STATE))),
    Spec("turn_step", "(7) for a turning walker, exact over T",
         "The state [v_tx^R, v_ty^R, xi1, xi2, omega_t] after T at constant (v, omega, omega_t): exact, "
         "finite and smooth at omega_t = 0 and omega = 0 (sinc form).",
         TURN_STATE + COMMAND + (_PERIOD,),
         tuple(_p(_T_NEXT[i], turning.step[i], _T_UNITS[i]) for i in range(5))),
    Spec("turn_step_jacobian", "(7) for a turning walker, exact over T",
         "The Jacobian F = d s_next / d s of turn_step (5x5, row-major).",
         TURN_STATE + COMMAND + (_PERIOD,),
         _turn_jacobian("F", turning.step_jacobian, _T_UNITS)),
    Spec("turn_process_noise", "(7), noise term, turning walker",
         "Q over T: the white world acceleration of eq. (7) (intensity q per axis) and a random walk of the "
         "turn rate (intensity q_omega); 5x5, row-major.",
         (_PERIOD, _p("q", estimation.q, "m^2/s^3", "acceleration noise intensity per axis"),
          _p("q_omega", turning.q_omega, "rad^2/s^3", "turn-rate noise intensity")),
         _matrix_ports("Q", turning.process_noise,
                       lambda i, j: _T_MULTIPLY.get((_T_UNITS[i], _T_UNITS[j]), "1"))),
    Spec("turn_measure_position_jacobian", "(7), measurement, turning walker",
         "The Jacobian H of measure_position on the turning walker's state (2x5, row-major).",
         TURN_STATE,
         _turn_jacobian("H", turning.position_measurement_jacobian, ["m", "m"])),
    Spec("turn_measure_range_bearing_jacobian", "(10), (11) at the target, turning walker",
         "The Jacobian H of measure_range_bearing on the turning walker's state (2x5, row-major).",
         TURN_STATE,
         _turn_jacobian("H", turning.range_bearing_measurement_jacobian, _RB_UNITS)),
    Spec("turn_predict", "(8) along an arc",
         "The person's position and velocity after the horizon tau along the arc of turn rate omega_t, "
         "in the current F_R.",
         RELATIVE + (TURN_STATE[4], _p("tau", tau, "s")),
         (_p("xs1", turning.predicted_position[0], "m"), _p("xs2", turning.predicted_position[1], "m"),
          _p("vs1", turning.predicted_velocity[0], "m/s"), _p("vs2", turning.predicted_velocity[1], "m/s"))),
    Spec("turn_meeting_residual", "(8), horizon along an arc",
         "|p(tau)|^2 - (v_max tau)^2 for the point p moving on the arc from xi: its smallest root "
         "tau >= 0 is the time to go over the arc.",
         RELATIVE + (TURN_STATE[4], _p("v_max", v_max, "m/s"), _p("tau", tau, "s")),
         (_p("residual", turning.meeting_residual, "m^2"),)),
    Spec("turn_standoff_velocity", "(8), (12), stand-off on an arc",
         "The velocity in F_R of a point s fixed in the walking frame of a person turning at omega_t "
         "(the stand-off point): it moves on a circle of the same centre and rate.",
         RELATIVE + (TURN_STATE[4], _p("s1", turning.s1, "m"), _p("s2", turning.s2, "m")),
         (_p("us1", turning.standoff_velocity[0], "m/s"), _p("us2", turning.standoff_velocity[1], "m/s"))),
)

BY_NAME = {s.name: s for s in SPECS}

# ---------------------------------------------------------------- arrival and motion limits
from . import arrival  # noqa: E402  (appended)

SPECS = SPECS + (
    Spec("arrival_trailing", "arrival behind or beside a moving person",
         "Who the robot trails: the person's speed, weighted by the cosine of the robot's line of sight to the "
         "side it arrives from (the direction s -> xi from the stand-off point s, F_R; 0 when negative), and the "
         "angle sigma from the person's walking direction to that direction; the inputs of arrival_widening.",
         RELATIVE + (_p("s1", arrival.s1, "m"), _p("s2", arrival.s2, "m")),
         (_p("trailing_speed", arrival.trailing_speed, "m/s"), _p("sigma", arrival.arrival_angle, "rad"))),
    Spec("arrival_widening", "arrival behind or beside a moving person, eq. (14) lag and brake limit",
         "How far the stop band is widened for a robot trailing a person at the speed u (arrival_trailing), "
         "walking at the angle sigma to the arrival direction, with the horizon tau: max(D - d - e_switch, "
         "u / brake - stop_margin - e_switch, 0), where D bounds the distance at which eq. (14) keeps pace with "
         "the goal (its lag u / (k1 (1 + u)) behind the person, and the lateral lag beside them), d = d_stop + "
         "stop_margin, with the horizon no longer than a settled robot's (at v_plan); fading from a person walking "
         "across the arrival direction to none for one walking straight at the robot (sigma = pi).",
         (_p("u", arrival.u, "m/s"), _p("sigma", sigma, "rad"), _p("tau", tau, "s"), GAINS[0],
          _p("brake", arrival.brake, "1/s"), _p("stop_margin", arrival.stop_margin, "m"),
          _p("e_switch", arrival.e_switch, "m"), GAINS[1], _p("d_stop", arrival.d_stop, "m"),
          _p("v_plan", arrival.v_plan, "m/s")),
         (_p("widening", arrival.band_widening, "m"),), shared=True),
    Spec("meeting_quadratic", "reachability at v_max",
         "The coefficients of q(t) = a t^2 + b t + c: a robot at v_max from the origin of F_R can come within "
         "d_stop of the person at xi moving at v_t^R at time t >= 0 iff q(t) <= 0; the person can be caught at "
         "all iff c <= 0, or a < 0, or b < 0 and (a = 0 or b^2 >= 4 a c).",
         RELATIVE + (_p("v_max", v_max, "m/s"), _p("d_stop", arrival.d_stop, "m")),
         (_p("a", arrival.meeting_quadratic[0], "m^2/s^2"), _p("b", arrival.meeting_quadratic[1], "m^2/s"),
          _p("c", arrival.meeting_quadratic[2], "m^2"))),
    Spec("stopping_speed", "deceleration limit",
         "The largest speed from which braking at a_max, one sample after the decision, stands before the "
         "clearance x is used up, against a person walking towards the robot at c: the positive root of "
         "v^2 / (2 a_max) + v (T + c / a_max) + c T = x (0 for x <= c T); x / T - c as a_max -> oo.",
         (_p("x", arrival.clearance, "m"), _p("c", arrival.closing, "m/s"), _p("T", T_sym, "s"),
          _p("a_max", arrival.a_max, "m/s^2")),
         (_p("v_stop", arrival.stopping_speed, "m/s"),)),
    Spec("braking_margin", "deceleration limit: the estimate's error of the distance",
         "The clearance set aside for the error of the estimated distance, for the stopping speed and the "
         "stop band's depth: stop_margin where the robot halts from v_max within one sample (a_max T >= "
         "v_max), else max(stop_margin, 3 sigma_r), sigma_r the estimated distance's standard deviation "
         "(the track's sigma_pos bounds it from above); 3: the Gaussian one-sided quantile 0.99865.",
         (_p("stop_margin", arrival.stop_margin, "m"), _p("sigma_r", arrival.sigma_range, "m"),
          _p("a_max", arrival.a_max, "m/s^2"), _p("T", T_sym, "s"), _p("v_max", v_max, "m/s")),
         (_p("margin", arrival.braking_margin, "m"),)),
    Spec("line_of_sight_deviation", "deceleration limit: the estimate's error along the line of sight",
         "The standard deviations of the estimated distance |xi| and of the estimated closing speed "
         "-(xi . v_t^R) / |xi| (the person's speed towards the robot), sqrt(J P J^T) with J their gradients "
         "with respect to the estimator state [v_tx^R, v_ty^R, xi1, xi2] and P its covariance (first order; "
         "|xi|^2 taken as at least 1e-18 m^2). sigma_r <= sigma_pos.",
         RELATIVE + tuple(_p(str(q), q, unit) for q, unit in (
             (arrival.Pvv11, "m^2/s^2"), (arrival.Pvv12, "m^2/s^2"), (arrival.Pvv22, "m^2/s^2"),
             (arrival.Pvx11, "m^2/s"), (arrival.Pvx12, "m^2/s"), (arrival.Pvx21, "m^2/s"), (arrival.Pvx22, "m^2/s"),
             (arrival.Pxx11, "m^2"), (arrival.Pxx12, "m^2"), (arrival.Pxx22, "m^2"))),
         (_p("sigma_r", arrival.range_deviation, "m"), _p("sigma_c", arrival.closing_deviation, "m/s"))),
    Spec("planned_closing", "deceleration limit: the estimate's error of the closing speed",
         "The person's speed towards the robot the braking plan is made for, from the estimated one c_hat "
         "(negative when they walk away): max(c_hat, 0) where the robot halts from v_max within one sample "
         "(a_max T >= v_max), else max(c_hat + 2.2 sigma_c, 0), sigma_c the estimated closing speed's "
         "standard deviation.",
         (_p("c_hat", arrival.closing_estimate, "m/s"), _p("sigma_c", arrival.sigma_closing, "m/s"),
          _p("a_max", arrival.a_max, "m/s^2"), _p("T", T_sym, "s"), _p("v_max", v_max, "m/s")),
         (_p("c_plan", arrival.planned_closing, "m/s"),)),
)

BY_NAME = {s.name: s for s in SPECS}

# ---------------------------------------------------------------- a person not seen
from . import unseen  # noqa: E402  (appended)

SPECS = SPECS + (
    Spec("unseen_clearance", "the clearance of a person not seen",
         "The clearance the robot may use when the person was last seen `a` seconds ago: d - d_stop - "
         "v_h max(a - a_0, 0), the worst case for a person who closes on the robot at up to v_h faster than "
         "estimated while unseen beyond the nominal interval a_0 between detections.",
         (_p("d", unseen.distance, "m"), _p("d_stop", unseen.d_stop, "m"), _p("track_age", unseen.age, "s"),
          _p("v_person_max", unseen.v_h, "m/s"), _p("unseen_after", unseen.a0, "s")),
         (_p("x_unseen", unseen.unseen_clearance, "m"),)),
)

BY_NAME = {s.name: s for s in SPECS}

# ---------------------------------------------------------------- a turn that fades
from . import fading  # noqa: E402  (appended)

SPECS = SPECS + (
    Spec("fade_predict", "(8) along a fading turn",
         "The stand-off point s (fixed in the person's walking frame) and the person after the horizon tau, "
         "for a turn rate omega_t exp(-lambda_turn u) that fades: the point's position and velocity and the "
         "person's velocity, in the current F_R (an 8-point Gauss-Legendre rule for the position; eq. 8 "
         "exactly at omega_t = 0).",
         RELATIVE + (TURN_STATE[4], _p("lambda_turn", fading.fade_rate, "1/s", "the rate at which the turn fades"),
                     _p("s1", fading.s1, "m"), _p("s2", fading.s2, "m"), _p("tau", tau, "s")),
         (_p("ps1", fading.standoff_position[0], "m"), _p("ps2", fading.standoff_position[1], "m"),
          _p("us1", fading.standoff_velocity[0], "m/s"), _p("us2", fading.standoff_velocity[1], "m/s"),
          _p("vs1", fading.predicted_velocity[0], "m/s"), _p("vs2", fading.predicted_velocity[1], "m/s")),
         shared=True),
)

BY_NAME = {s.name: s for s in SPECS}

# ---------------------------------------------------------------- the horizons over a turn
from . import turning_horizon as th  # noqa: E402  (appended)

_POINT = (_p("p1", th.p1, "m"), _p("p2", th.p2, "m"), _p("u1", th.u1, "m/s"), _p("u2", th.u2, "m/s"))

SPECS = SPECS + (
    Spec("turn_gap", "(8), horizon along a turn",
         "The gap g = |p| - v_max tau between a point at p moving at u (F_R) and the reach of a robot that "
         "left at v_max tau ago, and its rate dg/dtau = p.u / |p| - v_max; |p| = sqrt(max(|p|^2, 1e-300)).",
         _POINT + (_p("v_max", v_max, "m/s"), _p("tau", tau, "s")),
         (_p("g", th.guarded_gap, "m"), _p("dg", th.guarded_gap_rate, "m/s"))),
    Spec("turn_gap_rate_bound", "(8), horizon along a turn",
         "L = |v_t^R| + |omega_t| |s - xi| + v_max: a bound on |dg/dtau| for the point s fixed in the walking "
         "frame of a person at xi turning at omega_t, on an arc or a fading turn (s = xi: the person).",
         RELATIVE + (TURN_STATE[4], _p("s1", fading.s1, "m"), _p("s2", fading.s2, "m"), _p("v_max", v_max, "m/s")),
         (_p("L", th.gap_rate_bound, "m/s"),)),
    Spec("least_lag_criterion", "(8), least-lag horizon along a turn",
         "For a point at p moving at u after tau: k = 2 tau p.u - |p|^2 - (v_max tau)^2 = tau^2 d(f / tau)/dtau, "
         "f = |p|^2 - (v_max tau)^2, zero at the least-lag time; and the lag f / tau (tau at least 1e-9 s).",
         _POINT + (_p("v_max", v_max, "m/s"), _p("tau", tau, "s")),
         (_p("k", th.lag_criterion, "m^2"), _p("lag", th.lag, "m^2/s"))),
    Spec("least_lag_start", "(8), least-lag horizon",
         "The least-lag time sqrt(a0 / a2) of a point at xi moving straight at v_t^R, clipped to tau_max "
         "(tau_max where a2 <= a0 / tau_max^2, 0 at xi = 0): the start of the Newton steps over a turn.",
         RELATIVE + (_p("v_max", v_max, "m/s"), _p("tau_max", prediction.tau_max, "s")),
         (_p("tau", th.lag_start, "s"),)),
)

BY_NAME = {s.name: s for s in SPECS}
