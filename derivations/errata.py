"""Where the derivation disagrees with the paper.

Each entry names the equation, gives the paper's form and the derived form as
sympy objects (so the book renders them, not a retyped copy), says what the
code does, and names the test that fails if the disagreement were not real.
"""

from dataclasses import dataclass

import sympy as sp

from . import control as ctl
from . import error_system as es
from . import estimation as est
from . import kinematics as kin
from . import lyapunov as lyap
from . import prediction as pred
from .symbols import k1, tau, vt_norm


@dataclass(frozen=True)
class Erratum:
    key: str
    equations: str
    title: str
    paper: object  # sympy object, or a short text where the paper's error is a statement
    derived: object
    code: str
    test: str
    explanation: str


def _matrix(d, keys):
    return sp.Matrix([d[k] for k in keys])


ERRATA = (
    Erratum(
        "model-rotation", "(7)",
        "The target velocity in the robot frame is not constant when the robot turns",
        paper=kin.paper_relative_dynamics,
        derived=kin.relative_dynamics,
        code="The EKF and the simulator use the derived model by default; the paper's is selectable.",
        test="tests/test_errata.py::test_model_rotation",
        explanation=(
            "Differentiating eq. (5) along eq. (1) for a target of constant world velocity gives "
            "d/dt v_tx^R = omega v_ty^R and d/dt v_ty^R = -omega v_tx^R. The paper sets both to zero, "
            "which is right only while the robot does not turn."
        ),
    ),
    Erratum(
        "labels", "(11)-(13)",
        "alpha and theta_e are swapped between the definitions and the error system",
        paper=_matrix(es.paper_labels_rates, ("e", "alpha", "theta_e")),
        derived=_matrix(es.fixed_goal_rates, ("e", "alpha", "theta_e")),
        code=("alpha = atan2(xi2*, xi1*) (the bearing, which eq. (11) computes and calls theta_e) and "
              "theta_e = alpha - sigma. The paper's labels are kept as error_coordinates_paper, for the "
              "regression test and the book."),
        test="tests/test_errata.py::test_labels",
        explanation=(
            "Eq. (13) holds when alpha is the bearing of the goal and theta_e = alpha - sigma. With the "
            "paper's assignment (theta_e from eq. (11), alpha = theta_e - sigma) the rates are those shown "
            "as the paper's form: e and theta_e are driven by the bearing, so eq. (14) closes a different "
            "loop and the robot does not arrive from the specified angle."
        ),
    ),
    Erratum(
        "prediction", "(8), (10)",
        "The prediction uses the relative rate xi_dot, which contains the robot's own motion",
        paper=pred.paper_predicted_target,
        derived=pred.predicted_target,
        code=("The goal is xi + v_t^R tau with tau = n T (predict_goal); the paper's xi + xi_dot n T is kept "
              "as predict_goal_paper. Eq. (10) also writes xi_dot T where eq. (8) has n T: the code uses "
              "n T in both."),
        test="tests/test_errata.py::test_prediction",
        explanation=(
            "Where the target will be after tau depends on the target's velocity only. By eq. (6) xi_dot = "
            "v_t^R - (v, 0) + omega (xi2, -xi1): the paper's goal moves back as the robot drives forward "
            "and swings round as it turns."
        ),
    ),
    Erratum(
        "semidefinite", "(18)",
        "V_dot is negative semi-definite, not negative",
        paper=sp.StrictLessThan(lyap.V_dot_claimed, 0, evaluate=False),
        derived=sp.LessThan(lyap.V_dot_claimed, 0, evaluate=False),
        code="Nothing to change in the law; the tests and the book state V_dot <= 0 and use LaSalle.",
        test="tests/test_errata.py::test_semidefinite",
        explanation=(
            "V_dot = -k1 (1 + |v_t^R| cos^2 sigma) e^2 cos^2 alpha - k2 alpha^2 vanishes on the whole set "
            "{e = 0, alpha = 0} whatever theta_e, so '< 0' is false there; this is why the LaSalle step "
            "(20)-(24) is needed. Eq. (18) also prints V for V_dot and theta_e theta_e for theta_e theta_e_dot."
        ),
    ),
    Erratum(
        "moving-goal", "(13), (18)",
        "The proof covers a fixed goal; the predicted goal moves",
        paper=_matrix(es.paper_open_loop, ("e", "alpha", "theta_e")),
        derived=_matrix(es.moving_goal_rates, ("e", "alpha", "theta_e")),
        code=("The controller uses eq. (14) as designed. By default it predicts over the time to go where "
              "the goal can be met (continued by the least-lag time where it cannot): for a "
              "constant-velocity walker the goal then moves at v_t (1 + dtau/dt), slowly but not at rest "
              "(0.11 m/s on the straight walker with perfect sensing: dtau/dt is about -1.09, since the robot "
              "closes at v_max, not v_plan, and tau is clipped), so Theorem 1 does not strictly cover it "
              "either; moving_goal_terms gives the extra rates and the extra V_dot for a goal that moves "
              "(small with the time to go, large with the paper's fixed horizon)."),
        test="tests/test_errata.py::test_moving_goal",
        explanation=(
            "Eq. (13) is derived for a goal at rest. A goal moving with velocity u in F_R and a desired "
            "heading turning at omega^* add u1 cos(alpha) + u2 sin(alpha) to e_dot, (u2 cos(alpha) - "
            "u1 sin(alpha))/e to alpha_dot and theta_e_dot, and -omega^* to theta_e_dot; the extra V_dot "
            "has no sign, so Theorem 1 does not cover the interception of a walking person."
        ),
    ),
    Erratum(
        "lasalle-speed", "(23)",
        "The LaSalle step needs k1 > 0 only, not |v_t^R| > 0",
        paper=sp.Gt(vt_norm, 0, evaluate=False),
        derived=sp.Ge(vt_norm, 0, evaluate=False),
        code="Nothing to change; a standing target (|v_t^R| = 0) is covered by the same argument.",
        test="tests/test_errata.py::test_lasalle_speed",
        explanation=(
            "On {e = 0, alpha = 0}, alpha_dot = -k1 (1 + |v_t^R| cos^2 sigma) theta_e, and the factor is at "
            "least k1 > 0 for any |v_t^R| >= 0. The paper's 'since k1, |v_t^R| > 0' would exclude a target "
            "that stands still."
        ),
    ),
    Erratum(
        "units", "(14)",
        "The gain 1 + |v_t^R| cos^2 sigma adds a speed to a number",
        paper=ctl.gain / k1,
        derived=ctl.gain / k1,
        code=("Kept as printed, with |v_t^R| taken as its value in m/s; the dimensionless form would be "
              "1 + |v_t^R| cos^2 sigma / (1 m/s)."),
        test="tests/test_errata.py::test_units",
        explanation=(
            "With e in m, v in m/s and k1 in 1/s, the term k1 |v_t^R| e cos^2 sigma cos alpha is in m^2/s^2, "
            "not m/s: the law is only consistent with an implicit 1 s/m factor, so its tuning depends on the "
            "unit of speed."
        ),
    ),
)

ERRATA = ERRATA + (
    Erratum(
        "process-noise", "(7)",
        "The process noise drives the velocity only (and is not the angular velocity omega)",
        paper=est.paper_noise_input,
        derived=est.noise_input,
        code=("The EKF uses Q = process_noise(T, q): the walker's white acceleration of intensity q "
              "(m^2/s^3) per axis, discretised exactly over T and expressed in F_R."),
        test="tests/test_ekf.py::test_process_noise_is_white_acceleration",
        explanation=(
            "Eq. (7) adds an unspecified w(t) to all four rows, and the text calls it omega(t), the "
            "symbol of the robot's angular velocity. A person changes velocity by accelerating, and "
            "position only through velocity: with a white world acceleration the noise input is "
            "G = [I; 0], and over T the noise covariance is the white-noise-acceleration matrix, "
            "q [[T, T^2/2], [T^2/2, T^3/3]] per axis, correlated between position and velocity. "
            "Being isotropic it is unchanged by the rotation into F_R: it does not depend on omega."
        ),
    ),
)

ERRATA = ERRATA + (
    Erratum(
        "goal", "(8), (10), Theorem 1",
        "The goal is the person, but the robot must stop d_stop short of it",
        paper=pred.predicted_target,
        derived=pred.standoff_point + kin.vR * tau,
        code=("The default goal is the stand-off point d_stop in front of the predicted person, along the "
              "desired heading (standoff_point, then predict_goal), predicted over the time to go (the "
              "continuous horizon, goal_horizon), so that "
              "for a walker of constant velocity the goal moves slowly, at v_t (1 + dtau/dt) (the goal of "
              "Theorem 1 is at rest). The paper's goal (the person) and its fixed horizon n T stay selectable."),
        test="tests/test_simulation.py::test_paper_goal_leaves_the_angle_uncontrolled",
        explanation=(
            "Theorem 1 drives e, alpha and theta_e to zero together, at the goal. The paper's goal is the "
            "predicted person, and the safety stop halts the robot at the depth d_stop, where e is still about "
            "d_stop: theta_e, the approach-angle error, has not converged there, and nothing in the proof "
            "bounds it. Aiming at the stand-off point makes the stop the place where the errors vanish."
        ),
    ),
)

BY_KEY = {x.key: x for x in ERRATA}
