"""Goal geometry, eqs. (10)-(12), and the open-loop error system, eq. (13).

The error coordinates are defined in F_W for a goal at (g_x, g_y) with the
desired robot heading theta^* there:

* e, the distance from the robot to the goal (eq. 10);
* alpha, the bearing of the goal seen from the robot, psi - theta, where psi
  is the direction of the line from the robot to the goal;
* sigma, the desired heading relative to the current one, theta^* - theta
  (eq. 12);
* theta_e = alpha - sigma = psi - theta^*, the direction of that line seen
  from the desired frame F_R^*.

With these labels, differentiating along eq. (9) gives eq. (13) exactly. The
paper's eq. (11) computes the bearing but calls it theta_e, and sets
alpha = theta_e - sigma: with that assignment eq. (13) does not hold (see
``paper_labels_rates`` and the errata).
"""

import sympy as sp

from .cache import cached
from . import kinematics as kin
from .symbols import alpha, beta, e, omega, sigma, t, theta, theta_e, v, vR1, vR2, wrap, x, xs1, xs2, y

g_x, g_y, theta_star = sp.symbols("g_x g_y theta^*", real=True)
#: Velocity of a moving goal in F_R, and the rate of its desired heading.
u1, u2, omega_star = sp.symbols("u_1 u_2 omega^*", real=True)

_d = sp.Matrix([g_x - x, g_y - y])
_distance = sp.sqrt(_d[0] ** 2 + _d[1] ** 2)
_psi = sp.atan2(_d[1], _d[0])

#: The error coordinates in F_W, as functions of pose and goal.
world_coordinates = {
    "e": _distance,
    "alpha": _psi - theta,
    "theta_e": _psi - theta_star,
    "sigma": theta_star - theta,
}
#: The paper's assignment of labels: theta_e is the bearing, alpha = theta_e - sigma.
paper_world_coordinates = {
    "e": _distance,
    "theta_e": _psi - theta,
    "alpha": (_psi - theta) - (theta_star - theta),
    "sigma": theta_star - theta,
}


def _rates(coords, moving, bearing_symbol=alpha):
    """d/dt of each coordinate along eq. (9), in terms of (e, bearing, sigma).

    ``bearing_symbol`` names the bearing of the goal in the result: alpha with
    consistent labels, theta_e with the paper's.

    For a fixed goal, g and theta^* are constants. For a moving goal they are
    functions of time with velocity R(theta) u in F_W and heading rate omega^*.
    """
    funcs = {s: sp.Function(s.name)(t) for s in (x, y, theta, g_x, g_y, theta_star)}
    world_u = kin.rotation(theta) * sp.Matrix([u1, u2])
    rates = {x: kin.unicycle[0], y: kin.unicycle[1], theta: kin.unicycle[2]}
    if moving:
        rates.update({g_x: world_u[0], g_y: world_u[1], theta_star: omega_star})
    else:
        rates.update({g_x: sp.S.Zero, g_y: sp.S.Zero, theta_star: sp.S.Zero})
    # The goal seen from the robot at distance e and bearing alpha, with the
    # desired heading sigma relative to the robot's: this is what eqs. (10)-(12)
    # measure, and it eliminates the world coordinates.
    back = {
        g_x: x + e * sp.cos(bearing_symbol + theta),
        g_y: y + e * sp.sin(bearing_symbol + theta),
        theta_star: theta + sigma,
    }
    out = {}
    for name, expr in coords.items():
        d = sp.diff(expr.subs(funcs), t)
        d = d.subs({sp.Derivative(funcs[s], t): r.subs(funcs) for s, r in rates.items()})
        d = d.subs({f: s for s, f in funcs.items()}).subs(back)
        out[name] = sp.simplify(sp.trigsimp(sp.simplify(d)))
    return out


#: Eq. (13), derived for a fixed goal: the rates of (e, alpha, theta_e, sigma).
fixed_goal_rates = cached("error_system.fixed_goal_rates", lambda: _rates(world_coordinates, moving=False))
#: The same for a goal that moves with velocity u (in F_R) and turns at omega^*.
moving_goal_rates = cached("error_system.moving_goal_rates", lambda: _rates(world_coordinates, moving=True))
#: The terms a moving goal adds to eq. (13): what the paper's proof leaves out.
moving_goal_extra = cached("error_system.moving_goal_extra", lambda: {
    k: sp.simplify(moving_goal_rates[k] - fixed_goal_rates[k]) for k in fixed_goal_rates})
#: The rates with the paper's labels, for a fixed goal.
paper_labels_rates = cached("error_system.paper_labels_rates",
                            lambda: _rates(paper_world_coordinates, moving=False, bearing_symbol=theta_e))

#: Eq. (13) as printed (the order e, alpha, theta_e of the code).
paper_open_loop = {
    "e": -v * sp.cos(alpha),
    "alpha": -omega + v * sp.sin(alpha) / e,
    "theta_e": v * sp.sin(alpha) / e,
}

# ------------------------------------------------ eqs. (10)-(12) in F_R terms
#: Eq. (10): distance to the goal xi^*.
distance = sp.sqrt(xs1 ** 2 + xs2 ** 2)
#: Eq. (11): the bearing of the goal in F_R. With consistent labels this is alpha.
bearing = sp.atan2(xs2, xs1)
#: Eq. (12): the desired heading relative to the current one; it points
#: against the target's velocity, turned by the approach angle beta.
desired_heading = wrap(sp.atan2(-vR2, -vR1) + beta)

#: The target's speed |v_t^R|, which eq. (14) uses in its gain.
target_speed = sp.sqrt(vR1 ** 2 + vR2 ** 2)

#: Error coordinates (e, alpha, theta_e, sigma) from the goal and the target
#: velocity, with consistent labels and angles wrapped to (-pi, pi].
error_coordinates = {
    "e": distance,
    "alpha": bearing,
    "theta_e": wrap(bearing - desired_heading),
    "sigma": desired_heading,
}
#: The same with the paper's labels (eq. 11 read as theta_e, alpha = theta_e - sigma).
paper_error_coordinates = {
    "e": distance,
    "alpha": wrap(bearing - desired_heading),
    "theta_e": bearing,
    "sigma": desired_heading,
}
