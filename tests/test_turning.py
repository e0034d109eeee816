"""The turning walker: its derivation, its generated functions against
independent computations, and the time to go over an arc.

The generated functions are also compared with their sympy expressions,
entry by entry, in ``test_generated.py`` (every catalog entry is).
"""

import math

import mpmath
import numpy as np
import pytest
import sympy as sp

from derivations import kinematics as kin
from derivations import turning as tr
from derivations.symbols import T, omega, tau, unsinc, v, v_max
from interception import generated as G
from interception.estimation import turning as tn
from interception.people.walkers import CircleWalker

RNG = np.random.default_rng(11)


def _point(symbols, rng=RNG):
    return {s: sp.Float(rng.uniform(-2, 2), 30) for s in symbols}


def _closed(expr):
    """sinc and dsinc written out (for sympy at points away from their zeros)."""
    return unsinc(expr).replace(tr.dsinc, lambda a: (a * sp.cos(a) - sp.sin(a)) / a ** 2)


# ---------------------------------------------------------------- derivation
def test_dynamics_at_zero_turn_rate_is_eq7():
    rates = tr.relative_dynamics.subs(tr.omega_t, 0)
    assert sp.simplify(rates[:4, 0] - kin.relative_dynamics) == sp.zeros(4, 1)
    assert rates[4] == 0


def test_velocity_turns_at_the_relative_rate():
    """The velocity in F_R turns at omega_t - omega: d/dt of its direction."""
    vx, vy = tr.state[0], tr.state[1]
    rate = (vx * tr.relative_dynamics[1] - vy * tr.relative_dynamics[0]) / (vx ** 2 + vy ** 2)
    assert sp.simplify(rate - (tr.omega_t - omega)) == 0


def test_mean_rotation_is_the_integral():
    u, w = sp.symbols("u w", positive=True)
    exact = sp.Matrix([[sp.cos(w * u), -sp.sin(w * u)], [sp.sin(w * u), sp.cos(w * u)]]).integrate((u, 0, T)) / T
    assert sp.simplify(unsinc(tr.mean_rotation(w * T)) - exact) == sp.zeros(2, 2)


def test_step_solves_the_dynamics():
    """d step / dT = f(step) and step(T = 0) = s: the step is the flow of the dynamics."""
    flow = tr.step.applyfunc(_closed)
    lhs = flow.diff(T)
    rhs = tr.relative_dynamics.subs(dict(zip(tr.state, flow)), simultaneous=True)
    for _ in range(5):
        at = _point(list(tr.state) + [v, omega, T])
        assert max(abs(sp.N((lhs - rhs)[i].subs(at), 30)) for i in range(5)) < 1e-25
    at = _point(list(tr.state) + [v, omega])
    at[T] = sp.Float("1e-40", 30)
    assert max(abs(sp.N((flow - tr.state)[i].subs(at), 30)) for i in range(5)) < 1e-30


def test_dsinc_is_the_derivative_of_sinc():
    a = sp.Symbol("a", positive=True)
    assert sp.simplify(tr.dsinc(a).closed_form() - sp.diff(sp.sin(a) / a, a)) == 0
    assert tr.dsinc(0) == 0
    assert sp.diff(tr._Sinc(a), a) == tr.dsinc(a)


@pytest.mark.parametrize("a", [0.0, 1e-300, 1e-9, 0.1, 0.4999999, 0.5, 0.5000001, -0.5, 3.0, -2.0, 40.0])
def test_dsinc_generated_near_and_far_from_zero(a):
    """The printed form (series below 0.5, closed form above) against mpmath at 50 digits."""
    import casadi as ca
    x = ca.SX.sym("x")
    fn = sp.lambdify([sp.Symbol("x")], tr.dsinc(sp.Symbol("x")), modules=[ca],
                     printer=__import__("derivations.codegen", fromlist=["CasadiPrinter"]).CasadiPrinter())
    f = ca.Function("f", [x], [fn(x)])
    with mpmath.workdps(50):
        m = mpmath.mpf(a)
        want = mpmath.diff(lambda q: mpmath.sinc(q), m)
    got = float(f(a))
    assert abs(got - float(want)) <= 4e-15 * abs(float(want)) + 1e-300


# ---------------------------------------------------------------- generated vs independent
def _relative(pose, p, u):
    return np.array([float(o) for o in G.relative_state(*pose, *p, *u)])


@pytest.mark.parametrize("turn", [1, -1])
@pytest.mark.parametrize("command", [(0.5, 0.8), (0.0, 0.0), (1.0, -0.3)])
def test_step_follows_a_circle_walker_seen_from_a_unicycle(turn, command):
    """Truth in the world frame (CircleWalker, the exact unicycle step) seen through
    eq. (3), against turn_step applied in F_R, over 10 s at 15 Hz."""
    walker = CircleWalker(start=(4.0, 1.0), heading=2.0, speed=1.3, radius=2.5, turn=turn)
    dt, steps = 1 / 15, 150
    pose = np.array([0.0, 0.0, 0.3])
    p, u = walker.state(0.0)
    vR = _relative(pose, p, u)
    s = np.array([vR[2], vR[3], vR[0], vR[1], turn * 1.3 / 2.5])
    worst = 0.0
    for k in range(1, steps + 1):
        s = np.array([float(o) for o in G.turn_step(*s, *command, dt)])
        pose = np.array([float(o) for o in G.unicycle_step(*pose, *command, dt)])
        p, u = walker.state(k * dt)
        vR = _relative(pose, p, u)
        worst = max(worst, np.abs(s[:4] - [vR[2], vR[3], vR[0], vR[1]]).max())
    assert worst < 1e-11


def test_step_at_zero_turn_rate_is_the_constant_velocity_step():
    for _ in range(200):
        s = RNG.uniform(-3, 3, 4)
        cmd = (RNG.uniform(-1, 1), RNG.choice([0.0, RNG.uniform(-2, 2)]))
        dt = RNG.uniform(0.01, 1.0)
        ct = np.array([float(o) for o in G.turn_step(*s, 0.0, *cmd, dt)])
        cv = np.array([float(o) for o in G.relative_step(*s, *cmd, dt)])
        np.testing.assert_allclose(ct[:4], cv, rtol=0, atol=1e-13)
        F_ct = np.array([float(o) for o in G.turn_step_jacobian(*s, 0.0, *cmd, dt)]).reshape(5, 5)
        F_cv = np.array([float(o) for o in G.relative_step_jacobian(*s, *cmd, dt)]).reshape(4, 4)
        np.testing.assert_allclose(F_ct[:4, :4], F_cv, rtol=0, atol=1e-13)


@pytest.mark.parametrize("w", [0.0, 1e-12, -1e-7, 0.05, 0.7, -2.0])
def test_jacobian_is_the_derivative_of_the_step(w):
    """turn_step_jacobian against central differences of turn_step, also at and near omega_t = 0."""
    s = np.array([1.1, -0.4, 3.0, 1.5, w])
    cmd, dt, h = (0.6, 0.4), 0.4, 1e-6
    F = np.array([float(o) for o in G.turn_step_jacobian(*s, *cmd, dt)]).reshape(5, 5)
    for j in range(5):
        e = np.zeros(5)
        e[j] = h
        up = np.array([float(o) for o in G.turn_step(*(s + e), *cmd, dt)])
        down = np.array([float(o) for o in G.turn_step(*(s - e), *cmd, dt)])
        np.testing.assert_allclose(F[:, j], (up - down) / (2 * h), rtol=0, atol=1e-8)


def test_prediction_along_the_arc():
    """turn_predict is the step of a standing robot; at omega_t = 0 it is eq. (8)'s predict_goal;
    on a circle it stays on the circle."""
    for _ in range(100):
        xi, u = RNG.uniform(-5, 5, 2), RNG.uniform(-1.5, 1.5, 2)
        w, h = RNG.uniform(-2, 2), RNG.uniform(0, 8)
        xs1, xs2, vs1, vs2 = (float(o) for o in G.turn_predict(*xi, *u, w, h))
        nxt = [float(o) for o in G.turn_step(*u, *xi, w, 0.0, 0.0, h)]
        np.testing.assert_allclose([xs1, xs2, vs1, vs2], [nxt[2], nxt[3], nxt[0], nxt[1]], atol=1e-12)
        centre = xi + np.array([-u[1], u[0]]) / w  # left of the velocity for w > 0
        assert abs(np.hypot(*(np.array([xs1, xs2]) - centre)) - np.hypot(*u) / abs(w)) < 1e-9 * (1 + 1 / abs(w))
        cv = [float(o) for o in G.turn_predict(*xi, *u, 0.0, h)]
        np.testing.assert_allclose(cv[:2], [float(o) for o in G.predict_goal(*xi, *u, h)], atol=1e-12)


def test_process_noise_blocks():
    Q = np.array([float(o) for o in G.turn_process_noise(0.4, 0.3, 0.2)]).reshape(5, 5)
    Q_cv = np.array([float(o) for o in G.process_noise(0.4, 0.3)]).reshape(4, 4)
    np.testing.assert_array_equal(Q[:4, :4], Q_cv)
    assert Q[4, 4] == pytest.approx(0.2 * 0.4) and not Q[4, :4].any() and not Q[:4, 4].any()


def test_measurement_jacobians_do_not_see_the_turn_rate():
    s = [0.4, 1.0, 3.0, -2.0, 0.9]
    for name, cv in (("turn_measure_position_jacobian", "measure_position_jacobian"),
                     ("turn_measure_range_bearing_jacobian", "measure_range_bearing_jacobian")):
        H = np.array([float(o) for o in G.load(name)(*s)]).reshape(2, 5)
        np.testing.assert_array_equal(H[:, 4], 0)
        np.testing.assert_array_equal(H[:, :4].ravel(), [float(o) for o in G.load(cv)(*s[:4])])


# ---------------------------------------------------------------- time to go over an arc
ARC = tn.arc_time_to_go()


def _arc(*args):
    return float(ARC(*args))


def _scene(rng):
    return rng.uniform(-10, 10, 2), rng.uniform(-1.5, 1.5, 2), rng.uniform(0.3, 1.5)


def test_arc_time_to_go_without_turn_is_the_closed_form():
    rng = np.random.default_rng(3)
    for _ in range(1000):
        xi, u, vm = _scene(rng)
        assert abs(_arc(*xi, *u, 0.0, vm, 10.0) - float(G.time_to_go(*xi, *u, vm, 10.0))) < 1e-5


def test_arc_time_to_go_is_the_first_root_over_an_arc():
    """Against a dense scan of the generated residual (5e-4 s) for the first meeting."""
    grid = np.linspace(0.0, 10.0, 20001)
    residual = G.turn_meeting_residual.map(grid.size)
    rng = np.random.default_rng(4)
    for _ in range(300):
        xi, u, vm = _scene(rng)
        w = rng.uniform(-1.5, 1.5)
        got = _arc(*xi, *u, w, vm, 10.0)
        r = np.array(residual(*(np.full(grid.size, q) for q in (*xi, *u, w, vm)), grid)).ravel()
        first = grid[np.argmax(r <= 0)] if (r <= 0).any() else 10.0
        assert got == pytest.approx(first, abs=5e-4 + 1e-9)
        if got < 10.0:  # a meeting: the robot at v_max is there (residual 0 up to rounding)
            assert abs(float(G.turn_meeting_residual(*xi, *u, w, vm, got))) < 1e-6 * (1 + got ** 2)


def test_arc_time_to_go_is_continuous():
    """Small changes of the inputs change tau little, across a person slower than the robot."""
    rng = np.random.default_rng(5)
    for _ in range(200):
        xi, u, vm = _scene(rng)
        u = u * min(1.0, 0.9 * vm / np.hypot(*u))  # slower: a unique, simple root
        w = rng.uniform(-1.5, 1.5)
        base = _arc(*xi, *u, w, vm, 10.0)
        for d in rng.normal(0.0, 1e-7, (4, 7)):
            moved = _arc(xi[0] + d[0], xi[1] + d[1], u[0] + d[2], u[1] + d[3], w + d[4], vm + 1e-3 * abs(d[5]), 10.0)
            assert abs(moved - base) < 1e-3


@pytest.mark.parametrize("args", [(0, 0, 0, 0, 0, 1, 10), (0, 0, 1.3, 0, 0.5, 0.8, 10), (5, 0, 0, 0, 3, 1, 10),
                                  (5, 0, 1e-300, 0, 1e-300, 1e-9, 1e-9), (50, -50, 3, 3, -5, 1e-3, 1e3)])
def test_arc_time_to_go_is_finite_and_bounded(args):
    got = _arc(*args)
    assert math.isfinite(got) and 0.0 <= got <= args[-1]


def test_meeting_residual_is_its_definition():
    xs = tr.predicted_position
    assert sp.expand(tr.meeting_residual - (xs.dot(xs) - (v_max * tau) ** 2)) == 0


# ---------------------------------------------------------------- the policy's goal along the arc
from interception.control import policy as pol  # noqa: E402
from interception.control.controller import ControllerConfig, InterceptionController  # noqa: E402


def _inputs(config, xi, track=(0.0, 1.0, 0.0)):
    c = InterceptionController(config)
    return {**dict(zip(("xi1", "xi2", "vtx_R", "vty_R"), xi)), "v_prev": 0.0, "omega_prev": 0.0, "stopped": 0.0,
            **dict(zip(pol.TRACK, track)), **dict(zip(pol.PARAMETERS, c.parameters))}


@pytest.mark.parametrize("variant", [("consistent", "target", "stand-off", "time-to-go"),
                                     ("consistent", "target", "stand-off", "continuous"),
                                     ("consistent", "target", "person", "fixed"),
                                     ("paper", "paper", "person", "fixed")])
def test_policy_without_turn_is_the_straight_goal_exactly(variant):
    """omega_t = 0 (the appended input's default) gives predicted_goal's goal and command, bit for bit."""
    f = pol.policy(*variant)
    rng = np.random.default_rng(3)
    for _ in range(30):
        xi = [*rng.uniform(-8, 8, 2), *rng.uniform(-1.5, 1.5, 2)]
        x = _inputs(ControllerConfig(beta=float(rng.uniform(-1, 1))), xi)
        out = f.call({**x, "omega_t": 0.0})
        g = pol.predicted_goal({n: ca_dm(v) for n, v in x.items()}, *variant)
        for name, key in (("e", "e"), ("alpha", "alpha"), ("theta_e", "theta_e"), ("sigma", "sigma"), ("horizon", "tau")):
            assert float(out[name]) == float(g[key]), name
        assert f.call(x)["v"] == out["v"]  # the input left out is 0


def ca_dm(value):
    import casadi as ca

    return ca.DM(value)


@pytest.mark.parametrize("beta", [0.0, 0.6])
@pytest.mark.parametrize("turn", [1, -1])
def test_arc_goal_is_the_stand_off_point_where_the_circle_walker_will_be(turn, beta):
    """With the true turn rate and a fixed horizon, the goal is the stand-off point of the
    person tau later on their circle (the walker's own formula), seen from the robot now."""
    import casadi as ca

    walker = CircleWalker(start=(3.0, 2.0), heading=2.5, speed=1.3, radius=2.5, turn=turn)
    config = ControllerConfig(beta=beta, horizon_mode="fixed", horizon=60)
    pose = (0.5, -1.0, 0.4)
    for t in (0.0, 1.7, 4.2):
        p, u = walker.state(t)
        xi = [float(o) for o in G.relative_state(*pose, *p, *u)]
        x = {n: ca.DM(v) for n, v in _inputs(config, xi).items()}
        straight = pol.predicted_goal(x, goal="stand-off", horizon="fixed")
        g = pol.turning_goal(x, ca.DM(turn * 1.3 / 2.5), straight, goal="stand-off", horizon="fixed")
        pf, uf = walker.state(t + config.tau)
        xf = [float(o) for o in G.relative_state(*pose, *pf, *uf)]
        sigma = float(G.error_coordinates(*xf, beta)[3])
        s = [float(o) for o in G.standoff_point(xf[0], xf[1], sigma, config.d_stop + config.stop_margin)]
        np.testing.assert_allclose([float(g["xs1"]), float(g["xs2"])], s, rtol=0, atol=1e-12)
        assert float(g["sigma"]) == pytest.approx(sigma, abs=1e-12)


def test_arc_goal_time_to_go_meets_the_goal():
    """Over the time to go, a robot at v_plan covers the distance to the goal on the arc
    (where they meet within tau_max; a person faster than v_plan may not be met)."""
    import casadi as ca

    config = ControllerConfig(horizon_mode="time-to-go")
    rng = np.random.default_rng(5)
    met = 0
    for _ in range(40):
        xi = [*rng.uniform(3, 8, 1), *rng.uniform(-5, 5, 1), *rng.uniform(-1.2, 1.2, 2)]
        x = {n: ca.DM(v) for n, v in _inputs(config, xi).items()}
        w = ca.DM(rng.uniform(-0.8, 0.8))
        g = pol.turning_goal(x, w, pol.predicted_goal(x, horizon="time-to-go"), horizon="time-to-go")
        tau = float(g["tau"])
        assert 0 < tau <= config.tau_max
        if tau < config.tau_max:
            met += 1
            assert math.hypot(float(g["xs1"]), float(g["xs2"])) == pytest.approx(config.v_plan * tau, abs=1e-6)
    assert met >= 20


def test_controller_turn_rate_out_of_range():
    ctrl = InterceptionController()
    with pytest.raises(ValueError, match=r"omega_t must be a finite number with \|omega_t\| <= 10 rad/s"):
        ctrl(6.0, 3.0, 0.0, -1.2, omega_t=12.0)
    with pytest.raises(ValueError, match="omega_t"):
        ctrl(6.0, 3.0, 0.0, -1.2, omega_t=float("nan"))


class _KnownTurn:
    """Perfect sensing that also gives the person's true turn rate (the circle walker's)."""

    def __init__(self, rate):
        from interception.simulation.simulation import PerfectSensing

        self._perfect, self.rate = PerfectSensing(), rate

    def reset(self, seed=None):
        pass

    def estimate(self, *args):
        return self._perfect.estimate(*args)

    def track(self):
        return {**self._perfect.track(), "omega_t": self.rate}

    def summary(self):
        return {"sensing": "perfect, with the turn rate"}


def test_the_arc_goal_meets_the_circle_walker_at_the_right_angle():
    """Table I's circle walker (10 m radius at 1.2 m/s, turning right) with exact sensing: given its
    turn rate, the robot arrives facing the person from the specified angle (beta = 0) to within a
    degree, where the straight prediction misses by several."""
    from interception.simulation import simulation
    from interception.simulation import scenarios

    s = scenarios.get("circle")
    rate = s.walker.turn * s.walker.speed / s.walker.radius
    straight = simulation.simulate(s).metrics
    arc = simulation.simulate(s, sensing=_KnownTurn(rate)).metrics
    assert straight["arrived"] and arc["arrived"]
    assert abs(arc["approach_angle_error_deg"]) < 1.0 < abs(straight["approach_angle_error_deg"]) / 3


def test_prediction_model_on_the_command_line(capsys):
    import json

    from interception.cli import main

    assert main(["simulate", "--target", "circle", "--prediction-model", "imm", "--duration", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["estimation"]["model"] == "imm"
    assert main(["simulate", "--prediction-model", "ct", "--perfect-sensing"]) == 2
    assert "--prediction-model ct is the camera's estimator" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["table", "--prediction-model", "kalman"])
    assert "invalid choice: 'kalman'" in capsys.readouterr().err
