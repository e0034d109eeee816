"""A person who turns: the coordinated-turn walker seen from the moving robot.

Eq. (7) is derived for a person of constant world velocity. Here the person
walks at constant speed along a circle: their world velocity turns at a
constant rate omega_t (rad/s, positive to the left), the coordinated-turn
model of target tracking. omega_t = 0 is the straight walker of eq. (7).

State, eq. (7)'s with the turn rate appended:
s = [v_tx^R, v_ty^R, xi1, xi2, omega_t].

Derived, as eq. (7) is, from the world model and the frame change (2):

* continuous relative dynamics: the velocity in F_R turns at omega_t - omega,
  the position obeys eq. (6), omega_t is constant;
* the exact step over T at constant (v, omega): the person's displacement
  over the step is int_0^T R(omega_t u) du v_t^R, written with sinc so that
  it is finite and smooth at omega_t = 0 (as the unicycle step is at
  omega = 0), and the whole is seen from the robot's pose after the step;
* its Jacobian with respect to the state, in which the derivative of sinc
  appears: ``dsinc`` below, evaluated without the cancellation of
  (a cos a - sin a) / a^2 near a = 0;
* the measurement models of eq. (7) (position, or range and bearing), whose
  Jacobians get a zero column for omega_t;
* the process noise: the white world acceleration of eq. (7) (intensity q
  per axis) on the velocity, and a random walk of the turn rate (intensity
  q_omega, rad^2/s^3); their coupling through the model's nonlinearity (of
  order q_omega |v_t| T^2, second order in T) is left out;
* the prediction along the arc: the person's position and velocity after a
  horizon tau, in the current F_R;
* the motion of a point fixed in the person's walking frame (the stand-off
  point d_stop in front of them): it turns with the person, so it moves on a
  concentric circle at the same rate, with the velocity
  v_t^R + omega_t J (s - xi) (J the quarter turn), and the prediction and the
  time to go of the arc apply to it as to the person;
* the meeting residual of a robot at speed v_max and a point moving on the
  arc, whose smallest non-negative root is the time to go over the arc. It
  has no closed form; ``interception.estimation.turning`` finds it by a fixed number of
  bisection steps inside a casadi graph.
"""

import sympy as sp

from . import estimation as est
from . import kinematics as kin
from .symbols import T, omega, rotation, t, tau, theta, v, v_max, v_tx, v_ty, vR1, vR2, x, x_t, xi1, xi2, y, y_t

#: The person's turn rate, rad/s (positive: turning left).
omega_t = sp.Symbol("omega_t", real=True)
#: Intensity of the random walk of the turn rate, rad^2/s^3.
q_omega = sp.Symbol("q_omega", nonnegative=True)

#: The state: eq. (7)'s with the turn rate.
state = sp.Matrix([vR1, vR2, xi1, xi2, omega_t])


# ---------------------------------------------------------------- sinc's derivative
class dsinc(sp.Function):
    """d sinc(a) / da = (a cos a - sin a) / a^2, with the value 0 at a = 0.

    Printed for casadi (``_pythoncode``) and for mpmath (``_mpmathcode``) with
    the Taylor series near 0, where the closed form cancels: its relative
    rounding error is about 3 eps / a^2, 1.3e-15 at |a| = 0.5, and below that
    the series to a^17 is exact to 1e-23.
    """

    @classmethod
    def eval(cls, a):
        if a.is_zero:
            return sp.S.Zero

    def closed_form(self):
        a = self.args[0]
        return (a * sp.cos(a) - sp.sin(a)) / a ** 2

    @staticmethod
    def series_text(a):
        # sum_{k>=1} (-1)^k 2k a^(2k-1) / (2k+1)!
        terms = [f"({(-1) ** k * 2 * k}/{sp.factorial(2 * k + 1)})*({a})**{2 * k - 1}" for k in range(1, 10)]
        return " + ".join(terms)

    def _pythoncode(self, printer):
        a = printer._print(self.args[0])
        small = f"fabs({a}) < 0.5"
        safe = f"if_else({small}, 1, {a})"
        closed = f"(({safe})*cos({safe}) - sin({safe}))/({safe})**2"
        return f"if_else({small}, {self.series_text(a)}, {closed})"

    def _mpmathcode(self, printer):
        # 40 digits: the closed form loses log10(3 / a^2) of them, the series
        # to a^17 is exact to (a^2)^9 / 20!: switch at |a| = 1e-3.
        a = printer._print(self.args[0])
        series = " + ".join(f"mpf({(-1) ** k * 2 * k})/mpf({sp.factorial(2 * k + 1)})*({a})**{2 * k - 1}"
                            for k in range(1, 10))
        return f"(({series}) if fabs({a}) < mpf('1e-3') else (({a})*cos({a}) - sin({a}))/({a})**2)"


class _Sinc(sp.Function):
    """sinc for differentiation only: its derivative is ``dsinc``."""

    def fdiff(self, argindex=1):
        return dsinc(self.args[0])


def jacobian(matrix, wrt):
    """The Jacobian of an expression in sinc, with sinc' written as ``dsinc``."""
    return matrix.replace(sp.sinc, _Sinc).jacobian(wrt).replace(_Sinc, sp.sinc)


# ---------------------------------------------------------------- continuous dynamics
def _time_derivative(expr):
    """d/dt of an expression in (x, y, theta, x_t, y_t, v_tx, v_ty) for the robot
    on eq. (9) and a person whose world velocity turns at omega_t."""
    funcs = {s: sp.Function(s.name)(t) for s in (x, y, theta, x_t, y_t, v_tx, v_ty)}
    rates = {x: kin.unicycle[0], y: kin.unicycle[1], theta: kin.unicycle[2],
             x_t: v_tx, y_t: v_ty, v_tx: -omega_t * v_ty, v_ty: omega_t * v_tx}
    d = sp.diff(expr.subs(funcs), t)
    d = d.subs({sp.Derivative(funcs[s], t): r.subs(funcs) for s, r in rates.items()})
    return d.subs({f: s for s, f in funcs.items()})


#: Continuous relative dynamics, derived (eq. 3 and 5 along the turning walker),
#: d s / dt in the order of ``state``.
relative_dynamics = sp.Matrix([
    *kin._in_robot_frame(_time_derivative(kin.relative_velocity)),
    *kin._in_robot_frame(_time_derivative(kin.relative_position)),
    0,
])

# ---------------------------------------------------------------- exact step
_a = omega_t * T


def mean_rotation(a):
    """(1/T) int_0^T R(omega_t u) du for a = omega_t T: the mean rotation over a
    turn, in the form finite at a = 0 ((1 - cos a) / a = (a / 2) sinc(a / 2)^2)."""
    c = a / 2 * sp.sinc(a / 2) ** 2
    return sp.Matrix([[sp.sinc(a), -c], [c, sp.sinc(a)]])


_vR = sp.Matrix([vR1, vR2])
_person_displacement = T * mean_rotation(_a) * _vR
#: The robot's displacement over T in its frame at the start (eq. 9, exact).
_robot_displacement = kin.unicycle_step[:2, 0].subs({x: 0, y: 0, theta: 0, kin.dt: T})
_turn = rotation(omega * T).T
#: The exact step over T at constant (v, omega, omega_t), in the order of ``state``.
step = sp.Matrix([
    *(rotation((omega_t - omega) * T) * _vR),
    *(_turn * (kin.xi + _person_displacement - sp.Matrix(_robot_displacement))),
    omega_t,
])
#: Its Jacobian d step / d state (5x5), the filter's F.
step_jacobian = jacobian(step, state)

# ---------------------------------------------------------------- process noise
#: Q over T: eq. (7)'s white-acceleration block and the turn rate's random walk.
process_noise = sp.diag(est.process_noise, q_omega * T)

# ---------------------------------------------------------------- measurements
position_measurement = est.position_measurement
range_bearing_measurement = est.range_bearing_measurement
position_measurement_jacobian = position_measurement.jacobian(state)
range_bearing_measurement_jacobian = range_bearing_measurement.jacobian(state)

# ---------------------------------------------------------------- prediction
#: The person after the horizon tau, along the arc, in the current F_R:
#: position xi + tau M(omega_t tau) v_t^R and velocity R(omega_t tau) v_t^R.
predicted_position = kin.xi + tau * mean_rotation(omega_t * tau) * _vR
predicted_velocity = rotation(omega_t * tau) * _vR

# ---------------------------------------------------------------- meeting residual
#: |p(tau)|^2 - (v_max tau)^2 for the point p(tau) moving on the arc from xi:
#: positive while a robot at v_max cannot yet be there, zero at a meeting. The
#: square, not the norm, keeps it smooth where p = 0.
meeting_residual = sp.expand((predicted_position.T * predicted_position)[0]) - (v_max * tau) ** 2

# ---------------------------------------------------------------- the stand-off point on the arc
#: A point s fixed in the person's walking frame (offset s - xi along their
#: heading) turns with that frame at omega_t: its velocity in F_R is the
#: person's plus omega_t J (s - xi), and it moves on a circle of the same centre.
s1, s2 = sp.symbols("s1 s2", real=True)
_J = sp.Matrix([[0, -1], [1, 0]])
standoff_velocity = _vR + omega_t * _J * (sp.Matrix([s1, s2]) - kin.xi)
