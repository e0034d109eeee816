"""Relative kinematics of the robot and the target: eqs. (1)-(7) and (9).

Everything below is derived from two facts: the unicycle model (9) of the
robot and the frame change (2). The paper's printed forms are kept next to
the derived ones (``paper_*``) so that each can be checked against the other.
"""

import sympy as sp

from .cache import cached
from .symbols import (
    omega, rotation, t, theta, v, v_tx, v_ty, vR1, vR2, x, x_t, xi1, xi2,
    y, y_t, dt,
)

# ---------------------------------------------------------------- eq. (9), (1)
pose = sp.Matrix([x, y, theta])
#: Unicycle kinematics, eq. (9) (the first three rows of eq. (1)).
unicycle = sp.Matrix([v * sp.cos(theta), v * sp.sin(theta), omega])
target_position = sp.Matrix([x_t, y_t])
#: The target moves with velocity (v_tx, v_ty) in F_W (last rows of eq. 1).
target_velocity = sp.Matrix([v_tx, v_ty])

# ---------------------------------------------------------------- eq. (2), (3)
xi = sp.Matrix([xi1, xi2])
#: Eq. (2): the target position in F_W from its coordinates xi in F_R.
frame_change = sp.Matrix([x, y]) + rotation(theta) * xi

def _solve_frame_change():
    sol = sp.solve(list(frame_change - target_position), [xi1, xi2], dict=True)[0]
    return sp.Matrix([sp.simplify(sol[xi1]), sp.simplify(sol[xi2])])


#: Eq. (3), derived by solving eq. (2) for xi.
relative_position = cached("kinematics.relative_position", _solve_frame_change)

#: Eq. (3) as printed in the paper.
paper_relative_position = sp.Matrix([
    (x_t - x) * sp.cos(theta) + (y_t - y) * sp.sin(theta),
    (-x_t + x) * sp.sin(theta) + (y_t - y) * sp.cos(theta),
])

# ---------------------------------------------------------------- eq. (5)
#: Eq. (5): the target velocity expressed in F_R, derived as the rotation of
#: the F_W velocity by -theta (the same frame change as eq. 3).
relative_velocity = cached("kinematics.relative_velocity", lambda: sp.simplify(rotation(theta).T * target_velocity))
vR = sp.Matrix([vR1, vR2])


# ---------------------------------------------------------------- eq. (4), (6)
def _time_derivative(expr):
    """d/dt of an expression in (x, y, theta, x_t, y_t, v_tx, v_ty) along eq. (1).

    The target velocity is constant in F_W (the walking model the paper and the
    estimator assume); the robot follows the unicycle (9).
    """
    funcs = {s: sp.Function(s.name)(t) for s in (x, y, theta, x_t, y_t)}
    rates = {
        x: unicycle[0], y: unicycle[1], theta: unicycle[2],
        x_t: v_tx, y_t: v_ty,
    }
    timed = expr.subs(funcs)
    d = sp.diff(timed, t)
    d = d.subs({sp.Derivative(funcs[s], t): r.subs(funcs) for s, r in rates.items()})
    return d.subs({f: s for s, f in funcs.items()})


#: Eq. (4): the derivative of eq. (3) along eq. (1), in F_W velocities.
relative_position_rate_world = cached("kinematics.relative_position_rate_world",
                                      lambda: sp.simplify(_time_derivative(relative_position)))


def _in_robot_frame(expr):
    """Rewrite an expression of world quantities in (xi, v^R) by eqs. (2), (5)."""
    world_target = frame_change  # eq. (2)
    world_velocity = rotation(theta) * vR  # eq. (5) inverted
    expr = expr.subs({x_t: world_target[0], y_t: world_target[1]})
    expr = expr.subs({v_tx: world_velocity[0], v_ty: world_velocity[1]})
    return sp.simplify(sp.expand_trig(sp.expand(expr)))


#: Eq. (6): the relative kinematics in F_R, derived (eq. 4 rewritten by eq. 5).
relative_position_rate = cached("kinematics.relative_position_rate",
                                lambda: _in_robot_frame(relative_position_rate_world))

#: Eq. (4) and (6) as printed.
paper_relative_position_rate_world = sp.Matrix([
    v_tx * sp.cos(theta) + v_ty * sp.sin(theta) - v + omega * xi2,
    -v_tx * sp.sin(theta) + v_ty * sp.cos(theta) - omega * xi1,
])
paper_relative_position_rate = sp.Matrix([vR1 - v + omega * xi2, vR2 - omega * xi1])

# ---------------------------------------------------------------- eq. (7)
#: The estimator's state, ordered as in eq. (7).
estimator_state = sp.Matrix([vR1, vR2, xi1, xi2])
#: d/dt of the target velocity in F_R, derived from eq. (5) along eq. (1).
#: The paper takes it to be zero; it is not when the robot turns.
relative_velocity_rate = cached("kinematics.relative_velocity_rate",
                                lambda: _in_robot_frame(_time_derivative(relative_velocity)))

#: Eq. (7), derived: the complete relative model (the default).
relative_dynamics = sp.Matrix([*relative_velocity_rate, *relative_position_rate])
#: Eq. (7) as printed: the velocity in F_R is held constant.
paper_relative_dynamics = sp.Matrix([0, 0, *paper_relative_position_rate])

# ---------------------------------------------------------------- exact step
_s = sp.Symbol("s", nonnegative=True)
_heading = theta + omega * _s
_sx, _sy = cached("kinematics.unicycle_flow", lambda: (
    sp.integrate(v * sp.cos(_heading), (_s, 0, dt), conds="none"),
    sp.integrate(v * sp.sin(_heading), (_s, 0, dt), conds="none")))
#: The exact solution of eq. (9) over dt for constant (v, omega), as sympy
#: integrates it; conds="none" keeps the omega != 0 case only (singular at 0).
unicycle_flow = sp.Matrix([x + _sx, y + _sy, theta + omega * dt])

#: The same solution in the form that is finite and smooth at omega = 0:
#: the chord of the arc, length v dt sinc(omega dt / 2), at the mean heading.
_half = omega * dt / 2
unicycle_step = sp.Matrix([
    x + v * dt * sp.sinc(_half) * sp.cos(theta + _half),
    y + v * dt * sp.sinc(_half) * sp.sin(theta + _half),
    theta + omega * dt,
])
