"""One test per entry of derivations.errata.ERRATA, named by its ``test``
field: each shows the disagreement with the paper is real (a nonzero
difference at a witness point, where the paper's form is wrong) and where
the two agree. Several check the derived side against an independent
computation (finite differences along the exact motion, in mpmath).
"""

import ast
import pathlib

import mpmath
import pytest
import sympy as sp
from sympy.physics import units
from sympy.physics.units.systems.si import SI

from derivations import control as ctl, error_system as es, kinematics as kin, lyapunov as lyap
from derivations import prediction as pred
from derivations.errata import BY_KEY, ERRATA
from derivations.error_system import g_x, g_y, omega_star, theta_star, u1, u2
from derivations.symbols import (
    alpha, e, k1, k2, omega, sigma, tau, theta, theta_e, unsinc, v, v_tx, v_ty, vR1, vR2, vt_norm,
    x, x_t, xi1, xi2, y, y_t,
)
from interception import generated as G

ROOT = pathlib.Path(__file__).resolve().parent.parent


def simplified(expr):
    return sp.simplify(sp.expand_trig(sp.expand(expr)))


def is_zero(expr):
    if isinstance(expr, sp.MatrixBase):
        return all(is_zero(q) for q in expr)
    return simplified(expr) == 0


def nonzero_at(expr, point):
    values = [float(q) for q in (sp.Matrix(expr) if isinstance(expr, sp.MatrixBase) else [expr]).subs(point)]
    return max(abs(q) for q in values) > 1e-3


# ----------------------------------------------------------- finite differences
H = mpmath.mpf("1e-20")  # step of the central differences, at 60 digits


def _central(f, t0=0):
    with mpmath.workdps(60):
        return (f(t0 + H) - f(t0 - H)) / (2 * H)


def _robot_at(pose, command, t):
    """The exact unicycle motion (9) from ``pose`` for time t (mpmath, any t)."""
    x0, y0, th0 = pose
    v_, w_ = command
    if w_ == 0:
        return x0 + v_ * t * mpmath.cos(th0), y0 + v_ * t * mpmath.sin(th0), th0
    return (x0 + v_ / w_ * (mpmath.sin(th0 + w_ * t) - mpmath.sin(th0)),
            y0 - v_ / w_ * (mpmath.cos(th0 + w_ * t) - mpmath.cos(th0)), th0 + w_ * t)


# ------------------------------------------------------------------ (7)
@mpmath.workdps(60)
def test_model_rotation():
    erratum = BY_KEY["model-rotation"]
    gap = erratum.derived - erratum.paper
    assert is_zero(gap.subs(omega, 0))
    assert nonzero_at(gap, {omega: 0.5, vR1: 1.0, vR2: 0.3, xi1: 2, xi2: -1, v: 0.4})
    # Independently: a target of constant world velocity seen from a turning
    # robot, by finite differences of eqs. (3), (5) along the exact motion (9).
    pose, command = (mpmath.mpf("0.3"), mpmath.mpf("-1.2"), mpmath.mpf("0.7")), (mpmath.mpf("0.8"), mpmath.mpf("0.5"))
    target, velocity = (mpmath.mpf(4), mpmath.mpf("1.5")), (mpmath.mpf("-0.6"), mpmath.mpf("0.9"))

    def state(t):  # [v_tx^R, v_ty^R, xi1, xi2] at time t
        rx, ry, th = _robot_at(pose, command, t)
        dx, dy = target[0] + velocity[0] * t - rx, target[1] + velocity[1] * t - ry
        c, s = mpmath.cos(th), mpmath.sin(th)
        return mpmath.matrix([velocity[0] * c + velocity[1] * s, -velocity[0] * s + velocity[1] * c,
                              dx * c + dy * s, -dx * s + dy * c])

    measured = _central(state)
    now = state(0)
    point = {vR1: now[0], vR2: now[1], xi1: now[2], xi2: now[3], v: command[0], omega: command[1]}
    derived = [mpmath.mpf(str(q)) for q in erratum.derived.subs(point).evalf(40)]
    paper = [mpmath.mpf(str(q)) for q in erratum.paper.subs(point).evalf(40)]
    assert max(abs(measured[i] - derived[i]) for i in range(4)) < 1e-25
    assert max(abs(measured[i] - paper[i]) for i in range(2)) > 0.1  # the velocity rows
    assert max(abs(measured[i] - paper[i]) for i in range(2, 4)) < 1e-25  # eq. (6) is right


# ------------------------------------------------------------- (11)-(13)
def _coordinate_rates(coords, pose, command, goal, goal_motion=None):
    """d/dt of each world coordinate by finite differences along (9) for the
    robot and, if given, a goal moving with F_W velocity and heading rate."""
    functions = {k: sp.lambdify((x, y, theta, g_x, g_y, theta_star), c, modules="mpmath") for k, c in coords.items()}
    (gx0, gy0, ts0), (gvx, gvy, gw) = goal, (goal_motion or (0, 0, 0))

    def at(name):
        return lambda t: functions[name](*_robot_at(pose, command, t), gx0 + gvx * t, gy0 + gvy * t, ts0 + gw * t)

    return {k: _central(at(k)) for k in coords}


# A robot, a command and a goal, in general position (no angle near a cut).
POSE = (mpmath.mpf("0.2"), mpmath.mpf("-0.4"), mpmath.mpf("0.3"))
COMMAND = (mpmath.mpf("0.9"), mpmath.mpf("0.4"))
GOAL = (mpmath.mpf("3.1"), mpmath.mpf("1.7"), mpmath.mpf("1.1"))


def _consistent_point(pose, goal):
    """(e, alpha, theta_e, sigma) of ``goal`` seen from ``pose``, consistent labels."""
    dx, dy = goal[0] - pose[0], goal[1] - pose[1]
    psi = mpmath.atan2(dy, dx)
    return {e: mpmath.sqrt(dx ** 2 + dy ** 2), alpha: psi - pose[2], theta_e: psi - goal[2], sigma: goal[2] - pose[2]}


def _printed_13(point, command):
    return {k: mpmath.mpf(str(sp.N(r.subs({**point, v: command[0], omega: command[1]}), 40)))
            for k, r in es.paper_open_loop.items()}


@mpmath.workdps(60)
def test_labels():
    erratum = BY_KEY["labels"]
    # With the paper's labels theta_e is the bearing and alpha = theta_e - sigma:
    # put that alpha into the printed (13) and compare with the true rates.
    printed_on_paper_labels = sp.Matrix([es.paper_open_loop[k].subs(alpha, theta_e - sigma)
                                         for k in ("e", "alpha", "theta_e")])
    gap = erratum.paper - printed_on_paper_labels
    witness = {e: 1.5, theta_e: 0.4, sigma: 0.7, v: 1.0, omega: 0.2}
    assert nonzero_at(gap, witness)
    # With consistent labels the printed (13) holds exactly.
    assert is_zero(erratum.derived - sp.Matrix([es.paper_open_loop[k] for k in ("e", "alpha", "theta_e")]))
    # Independently, by finite differences of the world definitions along (9).
    point = _consistent_point(POSE, GOAL)
    printed = _printed_13(point, COMMAND)
    consistent = _coordinate_rates(es.world_coordinates, POSE, COMMAND, GOAL)
    paper = _coordinate_rates(es.paper_world_coordinates, POSE, COMMAND, GOAL)
    for k in ("e", "alpha", "theta_e"):
        assert abs(consistent[k] - printed[k]) < 1e-25, k
    assert max(abs(paper[k] - printed[k]) for k in ("e", "alpha", "theta_e")) > 0.1


# ---------------------------------------------------------------- (8)
def test_prediction():
    erratum = BY_KEY["prediction"]
    robot_motion = tau * (-sp.Matrix([v, 0]) + omega * sp.Matrix([xi2, -xi1]))
    assert is_zero(erratum.paper - erratum.derived - robot_motion)
    assert is_zero((erratum.paper - erratum.derived).subs({v: 0, omega: 0}))
    assert nonzero_at(erratum.paper - erratum.derived, {tau: 1, v: 0.5, omega: 0, xi1: 1, xi2: 1})
    assert nonzero_at(erratum.paper - erratum.derived, {tau: 1, v: 0, omega: 0.5, xi1: 1, xi2: 1})
    # The derived goal, mapped to F_W by eq. (2), is where the target will be.
    world_now = {xi1: kin.relative_position[0], xi2: kin.relative_position[1],
                 vR1: kin.relative_velocity[0], vR2: kin.relative_velocity[1]}
    future = (sp.Matrix([x, y]) + kin.rotation(theta) * erratum.derived).subs(world_now)
    assert is_zero(future - sp.Matrix([x_t + v_tx * tau, y_t + v_ty * tau]))
    paper_future = (sp.Matrix([x, y]) + kin.rotation(theta) * erratum.paper).subs(world_now)
    assert not is_zero(paper_future - sp.Matrix([x_t + v_tx * tau, y_t + v_ty * tau]))
    assert is_zero(pred.paper_predicted_world - (sp.Matrix([x, y]) + kin.rotation(theta) * erratum.paper))


# ---------------------------------------------------------------- (18)
def test_semidefinite():
    erratum = BY_KEY["semidefinite"]
    witness = {e: 0, alpha: 0, theta_e: sp.Rational(1, 3), sigma: sp.Rational(1, 5), vt_norm: 1, k1: 1, k2: 2}
    assert lyap.V.subs(witness) > 0  # not the equilibrium
    assert lyap.V_dot_claimed.subs(witness) == 0
    assert erratum.paper.subs(witness) == sp.false  # "V_dot < 0" fails there
    assert erratum.derived.subs(witness) == sp.true
    assert sp.expand(-lyap.V_dot_claimed).is_nonnegative  # V_dot <= 0 everywhere
    # The generated closed loop agrees: V_dot = 0 at that point with V > 0.
    V, V_dot = (float(q) for q in G.lyapunov_closed_loop(0.0, 0.0, 1 / 3, 0.2, 1.0, 1.0, 2.0))
    assert V > 0 and V_dot == 0


# --------------------------------------------------------- (13), moving goal
@mpmath.workdps(60)
def test_moving_goal():
    erratum = BY_KEY["moving-goal"]
    at_rest = {u1: 0, u2: 0, omega_star: 0}
    assert is_zero((erratum.derived - erratum.paper).subs(at_rest))
    assert nonzero_at(erratum.derived - erratum.paper,
                      {u1: 0.5, u2: -0.2, omega_star: 0.1, e: 2, alpha: 0.3, theta_e: -0.4, v: 1, omega: 0.2})
    # The extra V_dot has no sign: both signs occur.
    extra = sp.lambdify((e, alpha, theta_e, u1, u2, omega_star), lyap.moving_goal_extra)
    assert extra(2.0, 0.3, -0.4, 0.5, 0.0, 0.0) > 0 and extra(2.0, 0.3, -0.4, -0.5, 0.0, 0.0) < 0
    # Independently, by finite differences with a goal that moves: velocity
    # R(theta) u in F_W (u in the current F_R) and heading rate omega^*.
    u, w_star = (mpmath.mpf("0.5"), mpmath.mpf("-0.3")), mpmath.mpf("0.2")
    c, s = mpmath.cos(POSE[2]), mpmath.sin(POSE[2])
    motion = (c * u[0] - s * u[1], s * u[0] + c * u[1], w_star)
    measured = _coordinate_rates(es.world_coordinates, POSE, COMMAND, GOAL, motion)
    point = {**_consistent_point(POSE, GOAL), v: COMMAND[0], omega: COMMAND[1], u1: u[0], u2: u[1], omega_star: w_star}
    for k in ("e", "alpha", "theta_e", "sigma"):
        want = mpmath.mpf(str(sp.N(es.moving_goal_rates[k].subs(point), 40)))
        assert abs(measured[k] - want) < 1e-25, k
    printed = _printed_13(_consistent_point(POSE, GOAL), COMMAND)
    assert max(abs(measured[k] - printed[k]) for k in ("e", "alpha", "theta_e")) > 0.1
    # The time-to-go goal of a constant-velocity walker is not at rest: it moves
    # at v_t (1 + dtau/dt), and dtau/dt is not -1 (the robot closes at v_max).
    import numpy as np
    from interception.simulation import metrics
    from interception.simulation import simulation
    from interception.simulation import scenarios
    from interception.control.controller import InterceptionController

    s = scenarios.get("straight")
    ep = simulation.simulate(s, s.controller, sensing=s.sensing(perfect=True))
    k = ep.arrival_index
    t, goal = ep.t[:k], metrics.goal_world(ep)[:k]
    ctrl = InterceptionController(s.controller)
    tau = np.array([ctrl(*ep.estimate[j]).horizon for j in range(k)])
    speed = np.hypot(*np.gradient(goal, t, axis=0).T)
    claimed = np.hypot(*ep.person_velocity[:k].T) * np.abs(1 + np.gradient(tau, t))
    np.testing.assert_allclose(speed, claimed, atol=1e-9)
    assert 0.05 < np.median(speed) < 0.2 and np.median(np.gradient(tau, t)) < -1.05


# ---------------------------------------------------------------- (23)
def test_lasalle_speed():
    erratum = BY_KEY["lasalle-speed"]
    assert erratum.paper.subs(vt_norm, 0) == sp.false  # the paper's premise excludes a standing target
    assert erratum.derived.subs(vt_norm, 0) == sp.true
    # At |v_t^R| = 0 the step still holds: on {e = 0, alpha -> 0},
    # alpha_dot = -k1 theta_e, nonzero unless theta_e = 0 ...
    standing = lyap.alpha_rate_on_set.subs(vt_norm, 0)
    assert sp.simplify(standing + k1 * theta_e) == 0
    assert ctl.gain.subs(vt_norm, 0).is_positive
    recomputed = sp.limit(unsinc(ctl.closed_loop_rates["alpha"]).subs({e: 0, vt_norm: 0}), alpha, 0)
    assert sp.simplify(recomputed + k1 * theta_e) == 0
    # ... and so in the generated closed loop at alpha = 0 exactly.
    _, d_alpha, _ = (float(q) for q in G.closed_loop(0.0, 0.0, 0.5, 0.3, 0.0, 0.8, 2.0))
    assert d_alpha == pytest.approx(-0.8 * 0.5, rel=1e-15)


# ---------------------------------------------------------------- units
def test_units():
    erratum = BY_KEY["units"]
    speed = sp.Rational(13, 10) * units.meter / units.second
    with pytest.raises(ValueError, match="Dimension"):
        SI._collect_factor_and_dimension(erratum.paper.subs({vt_norm: speed, sigma: sp.Rational(2, 5)}))
    # Dividing by 1 m/s makes it a number.
    _, dim = SI._collect_factor_and_dimension(
        erratum.paper.subs({vt_norm: speed / (units.meter / units.second), sigma: sp.Rational(2, 5)}))
    assert SI.get_dimension_system().is_dimensionless(dim)
    # The consequence in eq. (14): the first term of v is a speed, the second is not.
    dims = {k1: 1 / (2 * units.second), e: 2 * units.meter, vt_norm: speed, alpha: sp.Rational(1, 5), sigma: sp.Rational(2, 5)}
    first = k1 * e * sp.cos(alpha)
    second = k1 * vt_norm * e * sp.cos(sigma) ** 2 * sp.cos(alpha)
    system = SI.get_dimension_system()
    assert system.equivalent_dims(SI._collect_factor_and_dimension(first.subs(dims))[1], units.velocity)
    assert not system.equivalent_dims(SI._collect_factor_and_dimension(second.subs(dims))[1], units.velocity)
    assert sp.simplify(ctl.paper_law["v"] - first - second) == 0


# ------------------------------------------------- the record and the tests
def _functions_in(path):
    return {n.name for n in ast.walk(ast.parse(path.read_text())) if isinstance(n, ast.FunctionDef)}


def test_every_erratum_names_an_existing_test():
    cited = []
    for erratum in ERRATA:
        file, _, name = erratum.test.partition("::")
        path = ROOT / file
        assert path.is_file(), f"{erratum.key}: {file} does not exist"
        assert name.startswith("test_") and name in _functions_in(path), f"{erratum.key}: no {name} in {file}"
        cited.append(erratum.test)
    assert len(cited) == len(set(cited)), "two errata cite the same test"
    assert len({x.key for x in ERRATA}) == len(ERRATA)
