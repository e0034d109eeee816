"""The target estimator's models: eq. (7) over one sampling period, the walker's
process noise, and the camera's measurement models.

The state is ordered as in eq. (7): s = [v_tx^R, v_ty^R, xi1, xi2]; the
robot's commands (v, omega), held constant over the period T, are known inputs.

Discretisation: exact. For fixed (v, omega) both forms of eq. (7) are affine
in the state, ds/dt = A(omega) s + b(v), so the state after T is
exp(A T) s + int_0^T exp(A u) du b. sympy computes this matrix exponential
in closed form (the augmented matrix [[A, b], [0, 0]] gives both terms); its
terms in 1/omega are then rewritten with sinc so that the step is finite and
smooth at omega = 0 (the robot driving straight).

Process noise: the person's world acceleration is white with intensity q
(m^2/s^3) per axis. In F_R it enters the velocity rows only and, being
isotropic, is unchanged by the rotation to F_R. Q = int_0^T Phi(u) G q G^T
Phi(u)^T du over the derived transition Phi: the continuous white-noise
acceleration matrix, independent of omega. The same Q (the noise of the
person, not of the filter's model) is used with the paper's model.

Measurements: the paper's Cartesian (xi1, xi2), and the camera's range and
bearing, the distance and bearing of eqs. (10)-(11) applied to the target
itself. Monocular depth from a person's apparent height has an error that
grows with range: sigma_d^2 = sigma_d0^2 + (c_d d)^2, with c_d a few percent.
"""

import sympy as sp

from .cache import cached
from . import error_system as es
from . import kinematics as kin
from .symbols import T, omega, rotation, wrap, xi1, xi2, xs1, xs2

#: The estimator state of eq. (7), [v_tx^R, v_ty^R, xi1, xi2].
state = kin.estimator_state
#: Intensity of the person's white acceleration, per axis, m^2/s^3.
q = sp.Symbol("q", positive=True)
#: Integration variable over the step.
_u = sp.Symbol("u", nonnegative=True)


# ---------------------------------------------------------------- transition
def affine_parts(rates):
    """(A, b) with rates = A s + b, for fixed (v, omega); checks it is affine."""
    A = rates.jacobian(state)
    b = sp.simplify(rates - A * state)
    if A.free_symbols & set(state) or b.free_symbols & set(state):
        raise ValueError("the model is not affine in the state")
    return A, b


def flow(rates, duration):
    """(Phi, c): the exact solution s(duration) = Phi s(0) + c, for omega != 0."""
    A, b = affine_parts(rates)
    M = sp.zeros(5, 5)
    M[:4, :4] = A
    M[:4, 4] = b
    E = sp.simplify((M * duration).exp())
    return E[:4, :4], E[:4, 4]


def smooth(expr):
    """Rewrite the terms in 1/omega with sinc, so that the expression is finite
    at omega = 0: sin(x) = x sinc(x) and 1 - cos(x) = x sin(x/2) sinc(x/2),
    with x = omega T. Entries without omega in a denominator are kept."""
    if not sp.denom(sp.together(expr)).has(omega):
        return expr
    x = omega * T
    expr = expr.subs({sp.sin(x): x * sp.sinc(x), sp.cos(x): 1 - x * sp.sin(x / 2) * sp.sinc(x / 2)})
    return sp.factor_terms(sp.expand(sp.cancel(expr)))


def discrete(rates):
    """(step, Phi, c) of a model over T, in the form finite at omega = 0."""
    Phi, c = flow(rates, T)
    Phi, c = Phi.applyfunc(smooth), c.applyfunc(smooth)
    return Phi * state + c, Phi, c


#: The derived eq. (7) over T (the default model): the velocity in F_R turns
#: by -omega T, the position by the same rotation after the relative motion.
step, transition, step_offset = cached("estimation.step", lambda: discrete(kin.relative_dynamics))
#: The paper's eq. (7) over T: the velocity in F_R is held.
paper_step, paper_transition, paper_step_offset = cached("estimation.paper_step",
                                                          lambda: discrete(kin.paper_relative_dynamics))

#: Jacobians of the steps with respect to the state (the EKF's F). Both models
#: are affine in the state, so F is the transition itself.
step_jacobian = step.jacobian(state)
paper_step_jacobian = paper_step.jacobian(state)

# ---------------------------------------------------------------- process noise
#: The continuous noise input: the acceleration drives the velocity rows.
noise_input = sp.Matrix([[1, 0], [0, 1], [0, 0], [0, 0]])
#: How the paper writes it: w(t) added to all four rows of eq. (7).
paper_noise_input = sp.eye(4)



def _process_noise():
    Phi_u = flow(kin.relative_dynamics, _u)[0]
    integrand = (Phi_u * noise_input * q * noise_input.T * Phi_u.T).applyfunc(sp.simplify)
    return integrand.applyfunc(lambda e: sp.simplify(sp.integrate(e, (_u, 0, T))))


#: The discretised white-acceleration noise of the walker in F_R over T.
process_noise = cached("estimation.process_noise", _process_noise)

# ---------------------------------------------------------------- measurements
#: The paper's measurement: the target's position in F_R.
position_measurement = sp.Matrix([xi1, xi2])
_at_target = {xs1: xi1, xs2: xi2}
#: The camera's measurement: depth (range) and bearing of the target in F_R,
#: eqs. (10)-(11) with the goal replaced by the target.
range_bearing_measurement = sp.Matrix([es.distance.subs(_at_target), es.bearing.subs(_at_target)])
position_measurement_jacobian = position_measurement.jacobian(state)
range_bearing_measurement_jacobian = range_bearing_measurement.jacobian(state)

depth, bearing_m = sp.symbols("d b", real=True)
sigma_d0, c_d, sigma_b = sp.symbols("sigma_d0 c_d sigma_b", nonnegative=True)
#: Depth and bearing noise variances: depth noise grows linearly with range.
range_bearing_variance = sp.Matrix([sigma_d0 ** 2 + (c_d * depth) ** 2, sigma_b ** 2])

z_d, z_b, h_d, h_b = sp.symbols("z_d z_b h_d h_b", real=True)
#: The innovation of a range-bearing measurement, its bearing wrapped to (-pi, pi].
range_bearing_residual = sp.Matrix([z_d - h_d, wrap(z_b - h_b)])

#: The point at depth d and bearing b in F_R (the inverse of the measurement).
range_bearing_position = rotation(bearing_m) * sp.Matrix([depth, 0])
_J = range_bearing_position.jacobian(sp.Matrix([depth, bearing_m]))
var_d, var_b = sp.symbols("var_d var_b", nonnegative=True)
#: Its covariance, linearised: J diag(var_d, var_b) J^T.
range_bearing_position_covariance = cached("estimation.range_bearing_position_covariance",
                                           lambda: (_J * sp.diag(var_d, var_b) * _J.T).applyfunc(sp.simplify))

p11, p22 = sp.symbols("p11 p22", nonnegative=True)  # variances
p12 = sp.Symbol("p12", real=True)
#: The standard deviation of a position along its worst direction: the square root of
#: the largest eigenvalue of its covariance [[p11, p12], [p12, p22]] (the track's sigma_pos).
position_deviation = sp.sqrt((p11 + p22) / 2 + sp.sqrt(((p11 - p22) / 2) ** 2 + p12 ** 2))

# ---------------------------------------------------------------- angles
angle = sp.Symbol("angle", real=True)
#: An angle wrapped to (-pi, pi].
wrapped_angle = wrap(angle)
