"""The estimator's models (derivations.estimation, generated) and the filter class.

The discrete models are checked against independent computations: sympy's
matrix exponential before the sinc rewrite, a fine RK4 integration of the
generated continuous eq. (7), and the world-frame truth (the exact unicycle
step and a target at constant world velocity, through eq. 3). The filter is
checked against a textbook Kalman filter written out here in numpy.
"""

import math

import casadi as ca
import numpy as np
import pytest
import scipy.linalg
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples

from derivations import errata
from derivations import estimation as est
from derivations import kinematics as kin
from derivations import prediction as pred
from derivations.symbols import unsinc
from interception import generated as G
from interception.estimation.ekf import FilterConfig, TargetEKF
from interception.evaluate import evaluate

finite = dict(allow_nan=False, allow_infinity=False)
speeds = st.floats(-2.0, 2.0, **finite)
positions = st.floats(-10.0, 10.0, **finite)
turn_rates = st.one_of(st.sampled_from([0.0, 1e-12, -1e-9, 1e-6]), st.floats(-2.0, 2.0, **finite))
periods = st.floats(1e-3, 0.5, **finite)

STEP = {"derived": ("relative_step", "relative_step_jacobian", "relative_dynamics"),
        "paper": ("relative_step_paper", "relative_step_jacobian_paper", "relative_dynamics_paper")}


def rates_in_state_order(name, s, v, omega):
    """The generated eq. (7) rates for the state [vtx, vty, xi1, xi2] (its ports are xi-first)."""
    vx, vy, x1, x2 = s
    d = G.load(name)(x1, x2, vx, vy, v, omega)
    return np.array([float(o) for o in d])


def rk4(name, s, v, omega, T, n=200):
    s = np.array(s, float)
    h = T / n
    for _ in range(n):
        k1 = rates_in_state_order(name, s, v, omega)
        k2 = rates_in_state_order(name, s + h / 2 * k1, v, omega)
        k3 = rates_in_state_order(name, s + h / 2 * k2, v, omega)
        k4 = rates_in_state_order(name, s + h * k3, v, omega)
        s = s + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return s


# ---------------------------------------------------------------- discretisation
@pytest.mark.parametrize("rates, step", [(kin.relative_dynamics, est.step),
                                         (kin.paper_relative_dynamics, est.paper_step)])
def test_step_is_the_matrix_exponential(rates, step):
    """The sinc form is the same function as sympy's exp(A T) solution (omega != 0)."""
    Phi, c = est.flow(rates, est.T)
    difference = (unsinc(step) - (Phi * est.state + c)).applyfunc(sp.simplify)
    assert difference == sp.zeros(4, 1)


@pytest.mark.parametrize("rates", [kin.relative_dynamics, kin.paper_relative_dynamics])
def test_flow_solves_the_ode(rates):
    """d/dT Phi(T) = A Phi(T) and Phi(0) = I: the flow is the solution of eq. (7)."""
    A, b = est.affine_parts(rates)
    Phi, c = est.flow(rates, est.T)
    assert (Phi.diff(est.T) - A * Phi).applyfunc(sp.simplify) == sp.zeros(4, 4)
    assert (c.diff(est.T) - A * c - b).applyfunc(sp.simplify) == sp.zeros(4, 1)
    assert Phi.subs(est.T, 0) == sp.eye(4) and c.subs(est.T, 0) == sp.zeros(4, 1)


@settings(max_examples=examples(60))
@given(st.tuples(speeds, speeds, positions, positions), speeds, turn_rates, periods,
       st.sampled_from(["derived", "paper"]))
def test_step_equals_fine_rk4_of_the_continuous_model(s, v, omega, T, model):
    step = np.array([float(o) for o in G.load(STEP[model][0])(*s, v, omega, T)])
    reference = rk4(STEP[model][2], s, v, omega, T)
    assert np.allclose(step, reference, rtol=1e-10, atol=1e-10)


def world_truth(s, v, omega, T, theta0=0.3):
    """The relative state after T from the world frame: exact unicycle, constant target velocity."""
    pose0 = np.array([1.0, -2.0, theta0])
    vx, vy, x1, x2 = s
    c, sn = math.cos(theta0), math.sin(theta0)
    target0 = pose0[:2] + np.array([c * x1 - sn * x2, sn * x1 + c * x2])
    velocity = np.array([c * vx - sn * vy, sn * vx + c * vy])
    pose1 = [float(o) for o in G.unicycle_step(*pose0, v, omega, T)]
    xi1, xi2, vtx, vty = (float(o) for o in G.relative_state(*pose1, *(target0 + velocity * T), *velocity))
    return np.array([vtx, vty, xi1, xi2])


@settings(max_examples=examples(100))
@given(st.tuples(speeds, speeds, positions, positions), speeds, turn_rates, periods)
def test_derived_step_equals_the_world_frame_truth(s, v, omega, T):
    step = np.array([float(o) for o in G.relative_step(*s, v, omega, T)])
    assert np.allclose(step, world_truth(s, v, omega, T), rtol=1e-12, atol=1e-12)


def test_paper_step_is_wrong_when_the_robot_turns():
    """The paper's model (7) holds the velocity in F_R: right only at omega = 0 (model-rotation)."""
    s = (0.0, -1.2, 4.0, 1.0)
    for omega, wrong in ((0.0, False), (0.8, True)):
        step = np.array([float(o) for o in G.relative_step_paper(*s, 0.5, omega, 0.5)])
        error = np.abs(step - world_truth(s, 0.5, omega, 0.5)).max()
        assert (error > 0.1) == wrong, error


def test_step_is_smooth_at_zero_turn_rate():
    s, v, T = (0.3, -1.0, 4.0, 1.0), 0.7, 0.1
    for name in ("relative_step", "relative_step_paper"):
        at0 = np.array([float(o) for o in G.load(name)(*s, v, 0.0, T)])
        near = np.array([float(o) for o in G.load(name)(*s, v, 1e-7, T)])
        assert np.all(np.isfinite(at0)) and np.abs(at0 - near).max() < 1e-6
        w = ca.SX.sym("w")
        d = ca.Function("d", [w], [ca.jacobian(ca.vertcat(*G.load(name)(*s, v, w, T)), w)])
        assert np.all(np.isfinite(np.array(d(0.0))))


@settings(max_examples=examples(60))
@given(st.tuples(speeds, speeds, positions, positions), speeds, turn_rates, periods,
       st.sampled_from(["derived", "paper"]))
def test_step_jacobian_equals_casadi_differentiation(s, v, omega, T, model):
    step, jacobian, _ = STEP[model]
    x = ca.SX.sym("x", 4)
    ad = ca.Function("ad", [x], [ca.jacobian(ca.vertcat(*G.load(step)(*ca.vertsplit(x), v, omega, T)), x)])
    F = np.array([float(o) for o in G.load(jacobian)(*s, v, omega, T)]).reshape(4, 4)
    assert np.allclose(F, np.array(ad(s)), rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------- process noise
DERIVED_A = sp.lambdify(kin.omega, est.affine_parts(kin.relative_dynamics)[0])


def Q_of(T, q):
    return np.array([float(o) for o in G.process_noise(T, q)]).reshape(4, 4)


@settings(max_examples=examples(30))
@given(periods, st.floats(1e-3, 1.0, **finite), st.floats(-2.0, 2.0, **finite))
def test_process_noise_is_white_acceleration(T, q, omega):
    """Q is int_0^T Phi G q G' Phi' du of the derived eq. (7) (quadrature with scipy's
    expm) whatever omega, equals the world white-noise-acceleration matrix rotated into
    F_R, and the noise enters the velocity rows only (erratum process-noise)."""
    A = np.array([[0, omega, 0, 0], [-omega, 0, 0, 0], [1, 0, 0, omega], [0, 1, -omega, 0]], float)
    assert np.allclose(A, np.array(DERIVED_A(omega), dtype=float))
    G_in = np.vstack([np.eye(2), np.zeros((2, 2))])
    nodes, weights = np.polynomial.legendre.leggauss(20)
    u = (nodes + 1) * T / 2
    quadrature = sum(w * T / 2 * scipy.linalg.expm(A * ui) @ G_in @ G_in.T @ scipy.linalg.expm(A * ui).T * q
                     for w, ui in zip(weights, u))
    Q = Q_of(T, q)
    assert np.allclose(Q, quadrature, rtol=1e-10, atol=1e-14)
    # Per world axis: q [[T, T^2/2], [T^2/2, T^3/3]] in (velocity, position); a rotation leaves it.
    per_axis = q * np.array([[T, T ** 2 / 2], [T ** 2 / 2, T ** 3 / 3]])
    c, s_ = math.cos(omega * T), math.sin(omega * T)
    Rot = np.kron(np.eye(2), np.array([[c, s_], [-s_, c]]))
    world = np.kron(per_axis, np.eye(2))
    assert np.allclose(Q, Rot @ world @ Rot.T, rtol=1e-12, atol=1e-15)
    assert np.all(np.linalg.eigvalsh(Q) > 0)
    entry = errata.BY_KEY["process-noise"]
    assert entry.derived[2:, :] == sp.zeros(2, 2) and entry.paper[2:, :] != sp.zeros(2, 2)


def test_process_noise_matches_a_simulated_walker():
    """Monte Carlo: a walker with white world acceleration (fine Euler-Maruyama),
    seen from a turning robot: the spread of the relative state after T is Q."""
    rng = np.random.default_rng(0)
    T, q, omega, v, runs, sub = 0.5, 0.2, 0.8, 0.5, 20000, 50
    h = T / sub
    p = np.zeros((runs, 2))
    u = np.zeros((runs, 2))
    for _ in range(sub):
        a = rng.standard_normal((runs, 2)) * math.sqrt(q / h)
        p += u * h + a * h * h / 2
        u += a * h
    pose1 = [float(o) for o in G.unicycle_step(0.0, 0.0, 0.0, v, omega, T)]
    xi1, xi2, vtx, vty = evaluate("relative_state", *pose1, p[:, 0], p[:, 1], u[:, 0], u[:, 1])
    mean_target = [float(o) for o in G.relative_state(*pose1, 0.0, 0.0, 0.0, 0.0)]
    samples = np.column_stack([vtx, vty, xi1 - mean_target[0], xi2 - mean_target[1]])
    empirical = np.cov(samples.T)
    Q = Q_of(T, q)
    assert np.allclose(empirical, Q, atol=4 * np.sqrt(np.outer(np.diag(Q), np.diag(Q)) * 2 / runs))


# ---------------------------------------------------------------- measurements
@settings(max_examples=examples(100))
@given(st.floats(0.3, 30.0, **finite), st.floats(-math.pi, math.pi, **finite))
def test_range_bearing_round_trip(depth, bearing):
    xi1, xi2 = (float(o) for o in G.range_bearing_position(depth, bearing, 0.0, 0.0)[:2])
    d, b = (float(o) for o in G.measure_range_bearing(0.0, 0.0, xi1, xi2))
    assert math.isclose(d, depth, rel_tol=1e-12)
    assert abs(float(G.wrap_angle(b - bearing))) < 1e-12
    assert math.isclose(d, math.hypot(xi1, xi2), rel_tol=1e-12) and abs(b - math.atan2(xi2, xi1)) < 1e-12


@settings(max_examples=examples(60))
@given(st.tuples(speeds, speeds, positions, positions).filter(lambda s: math.hypot(s[2], s[3]) > 0.1),
       st.sampled_from([("measure_range_bearing", "measure_range_bearing_jacobian"),
                        ("measure_position", "measure_position_jacobian")]))
def test_measurement_jacobians_equal_casadi_differentiation(s, names):
    x = ca.SX.sym("x", 4)
    ad = ca.Function("ad", [x], [ca.jacobian(ca.vertcat(*G.load(names[0])(*ca.vertsplit(x))), x)])
    H = np.array([float(o) for o in G.load(names[1])(*s)]).reshape(2, 4)
    assert np.allclose(H, np.array(ad(s)), rtol=1e-12, atol=1e-12)


@settings(max_examples=examples(200))
@given(st.floats(-20.0, 20.0, **finite), st.floats(-20.0, 20.0, **finite))
def test_residual_wraps_the_bearing(zb, hb):
    dd, db = (float(o) for o in G.range_bearing_residual(5.0, zb, 4.0, hb))
    assert dd == 1.0
    assert -math.pi <= db <= math.pi + 1e-12
    k = (zb - hb - db) / (2 * math.pi)
    assert abs(k - round(k)) < 1e-9


def test_range_bearing_noise_model():
    var_d, var_b = (float(o) for o in G.range_bearing_variance(10.0, 0.05, 0.03, 0.01))
    assert math.isclose(var_d, 0.05 ** 2 + 0.3 ** 2) and math.isclose(var_b, 1e-4)
    d, b, vd, vb = 8.0, 0.7, 0.04, 1e-4
    out = [float(o) for o in G.range_bearing_position(d, b, vd, vb)]
    J = np.array([[math.cos(b), -d * math.sin(b)], [math.sin(b), d * math.cos(b)]])
    P = J @ np.diag([vd, vb]) @ J.T
    assert np.allclose(out[2:], [P[0, 0], P[0, 1], P[1, 1]], rtol=1e-12)


# ---------------------------------------------------------------- time to go
def gap(s, v_max, tau):
    """|xi + v^R tau| - v_max tau: positive while the robot cannot yet be there."""
    x1, x2, vx, vy = s
    return math.hypot(x1 + vx * tau, x2 + vy * tau) - v_max * tau


@settings(max_examples=examples(300))
@given(st.tuples(positions, positions, speeds, speeds), st.floats(0.2, 2.0, **finite))
def test_time_to_go_is_the_first_meeting(s, v_max):
    tau_max = 20.0
    tau = float(G.time_to_go(*s, v_max, tau_max))
    assert 0.0 <= tau <= tau_max
    grid = np.linspace(0.0, tau, 200)[:-1]
    assert all(gap(s, v_max, t) > -1e-9 for t in grid)  # no earlier meeting
    if tau < tau_max:
        assert abs(gap(s, v_max, tau)) < 1e-9 * max(1.0, math.hypot(*s[:2]))
    else:  # none before tau_max
        assert all(gap(s, v_max, t) > -1e-9 for t in np.linspace(0.0, tau_max, 400))


def test_time_to_go_cases():
    assert float(G.time_to_go(5.0, 0.0, -1.0, 0.0, 1.0, 9.0)) == pytest.approx(2.5)  # head-on
    assert float(G.time_to_go(3.0, 4.0, 0.0, 0.0, 1.0, 9.0)) == pytest.approx(5.0)  # standing
    assert float(G.time_to_go(5.0, 0.0, 1.0, 0.0, 1.0, 9.0)) == 9.0  # as fast, moving away
    assert float(G.time_to_go(5.0, 0.0, 2.0, 0.0, 1.0, 9.0)) == 9.0  # faster, moving away
    assert float(G.time_to_go(3.0, 4.0, 0.0, 0.0, 1.0, 2.0)) == 2.0  # clipped
    assert float(G.time_to_go(0.0, 0.0, 1.0, 0.0, 1.0, 9.0)) == 0.0  # already there
    # The closed form is a root of the meeting condition, symbolically.
    assert sp.simplify(pred.meeting_condition.subs(pred.tau, pred.meeting_time)) == 0


# ---------------------------------------------------------------- the filter class
def test_cartesian_filter_equals_a_textbook_kalman_filter():
    """30 steps of a turning robot: the filter (filterpy, Joseph form) and the textbook
    Kalman filter (P = (I - K H) P_prior) written out here agree. The model is affine
    in the state, so the EKF is this linear filter exactly."""
    rng = np.random.default_rng(1)
    q, T = 0.05, 1 / 15
    x = np.array([0.3, -1.1, 5.0, 2.0])
    P = np.array([[0.5, 0.1, 0.02, 0.0], [0.1, 0.4, 0.0, 0.01], [0.02, 0.0, 0.04, 0.005],
                  [0.0, 0.01, 0.005, 0.05]])
    ekf = TargetEKF(FilterConfig(measurement="cartesian", q=q, gate_probability=1 - 1e-12, clutter_density=0.0))
    ekf.set_state(x, P)
    H = np.hstack([np.zeros((2, 2)), np.eye(2)])
    for k in range(30):
        v, omega = 0.5, 0.8 + 0.1 * math.sin(k)
        z = rng.normal([4.0, 1.5], 0.1)
        R = np.array([[0.01, 0.002], [0.002, 0.02]])
        F = np.array([float(o) for o in G.relative_step_jacobian(*x, v, omega, T)]).reshape(4, 4)
        x_prior = np.array([float(o) for o in G.relative_step(*x, v, omega, T)])
        P_prior = F @ P @ F.T + Q_of(T, q)
        K = P_prior @ H.T @ np.linalg.inv(H @ P_prior @ H.T + R)
        x, P = x_prior + K @ (z - H @ x_prior), (np.eye(4) - K @ H) @ P_prior
        ekf.predict(v, omega, T)
        assert ekf.update(z, R).status == "accepted"
        assert np.allclose(ekf.x, x, rtol=1e-10, atol=1e-12)
        assert np.allclose(ekf.P, P, rtol=1e-8, atol=1e-13)


def test_range_bearing_update_is_linearised_at_the_prior():
    x = np.array([0.0, -1.0, 6.0, 2.0])
    P = np.diag([0.3, 0.3, 0.05, 0.05])
    c = FilterConfig(gate_probability=1 - 1e-12)
    ekf = TargetEKF(c)
    ekf.set_state(x, P)
    z = np.array([6.4, 0.35])
    ekf.update(z)
    r = math.hypot(x[2], x[3])
    H = np.array([[0, 0, x[2] / r, x[3] / r], [0, 0, -x[3] / r ** 2, x[2] / r ** 2]])
    R = np.diag([c.sigma_depth0 ** 2 + (c.depth_fraction * r) ** 2, c.sigma_bearing ** 2])
    S = H @ P @ H.T + R
    K = P @ H.T @ np.linalg.inv(S)
    y = z - [r, math.atan2(x[3], x[2])]
    assert np.allclose(ekf.x, x + K @ y, rtol=1e-12)


def test_bearing_residual_is_wrapped_in_the_filter():
    """A person just behind the robot, seen across the +-pi cut: a small innovation."""
    ekf = TargetEKF()
    ekf.set_state([0.0, 0.0, -5.0, 0.01], np.diag([0.3, 0.3, 0.05, 0.05]))
    y, S, nis = ekf.innovation([5.0, -math.pi + 0.001])
    assert abs(y[1, 0]) < 0.01 and nis < 1.0
    assert ekf.update([5.0, -math.pi + 0.001]).status == "accepted"


def test_initialisation_from_the_first_detection():
    c = FilterConfig(sigma_velocity0=1.0)
    ekf = TargetEKF(c)
    assert ekf.update([8.0, 0.5]).status == "initialised"
    x, P = ekf.x, ekf.P
    assert np.allclose(x, [0, 0, 8 * math.cos(0.5), 8 * math.sin(0.5)])
    var_d = c.sigma_depth0 ** 2 + (c.depth_fraction * 8) ** 2
    J = np.array([[math.cos(0.5), -8 * math.sin(0.5)], [math.sin(0.5), 8 * math.cos(0.5)]])
    assert np.allclose(P[2:, 2:], J @ np.diag([var_d, c.sigma_bearing ** 2]) @ J.T)
    assert np.allclose(P[:2, :2], np.eye(2)) and np.all(P[:2, 2:] == 0)
    # The second detection gives the velocity.
    ekf.predict(0.0, 0.0, 0.5)
    ekf.update([8.0 - 0.5 * 1.2, 0.5])
    assert ekf.x[0] < -0.5


def test_track_is_reinitialised_after_a_long_loss():
    c = FilterConfig(measurement="cartesian", reinit_after=1.0, max_rejections=3)
    ekf = TargetEKF(c)
    ekf.update([5.0, 0.0])
    for _ in range(60):
        ekf.predict(0.0, 0.0, 0.02)
    assert ekf.lost
    assert ekf.update([-3.0, 4.0]).status == "reinitialised"
    assert np.allclose(ekf.x, [0, 0, -3, 4])
    # Three rejections in a row lose the track too.
    for _ in range(3):
        ekf.predict(0.0, 0.0, 0.02)
        assert ekf.update([30.0, 30.0]).status == "rejected"
    assert ekf.lost and ekf.update([30.0, 30.0]).status == "reinitialised"


def test_missed_detection_changes_nothing():
    ekf = TargetEKF()
    ekf.update([5.0, 0.2])
    x, P = ekf.x, ekf.P
    assert ekf.update(None).status == "missed"
    assert np.array_equal(ekf.x, x) and np.array_equal(ekf.P, P)


def test_config_is_checked():
    for bad in (dict(process="other"), dict(q=-1.0), dict(gate_probability=1.0), dict(sigma_velocity0=0.0),
                dict(max_rejections=0), dict(sigma_depth0=0.0, depth_fraction=0.0)):
        with pytest.raises(ValueError, match=next(iter(bad))):
            FilterConfig(**bad)
    assert FilterConfig().gate == pytest.approx(9.2103, abs=1e-4)
