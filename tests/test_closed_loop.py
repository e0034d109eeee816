"""Theorem 1, simulated: the fixed-goal error system (13) closed by eq. (14).

The right-hand side is composed of the generated functions `control_law`
(14), `saturate` and `open_loop` (13, with sigma_dot = -omega), and integrated
by CVODES with tight tolerances. Documented ranges and tolerances:

* initial errors e in [0.2, 20] m, alpha, theta_e, sigma in (-pi, pi);
* gains k1 in [0.2, 2] 1/s, k2 in [k1, 4 k1], target speed |v_t^R| in [0, 1.5] m/s;
* V (eq. 17) never increases by more than 1e-9 V(0) between output samples
  (the integrator's relative tolerance is 1e-10);
* e, |alpha| and |theta_e| are below 1e-3 by the time t_end = 40 / r, where
  r is the slowest decay rate of the closed loop linearised at the origin
  (from the Jacobian of the generated `closed_loop` at 0, with the smallest
  gain k1 (1 + |v_t^R| cos^2 sigma) = k1); with saturation (v_max = 1 m/s,
  omega_max = 1.5 rad/s) t_end grows by 2 e(0) / v_max, the time the robot
  may spend driving at its speed limit.
"""

import functools

import casadi as ca
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples

from interception import generated as G

V_MAX, OMEGA_MAX = 1.0, 1.5
SAMPLES = 2001
ANGLE = st.floats(-np.pi + 1e-3, np.pi - 1e-3)


@functools.cache
def integrator(saturated):
    """States (e, alpha, theta_e, sigma), parameters (vt_norm, k1, k2, t_end), time scaled to [0, 1]."""
    s = ca.SX.sym("s", 4)
    p = ca.SX.sym("p", 4)
    v, omega = G.control_law(s[0], s[1], s[2], s[3], p[0], p[1], p[2])
    if saturated:
        v, omega, _ = G.saturate(v, omega, V_MAX, OMEGA_MAX)
    rates = ca.vertcat(*G.open_loop(s[0], s[1], s[2], v, omega))
    grid = np.linspace(0.0, 1.0, SAMPLES)[1:]
    return ca.integrator("cl", "cvodes", {"x": s, "p": p, "ode": p[3] * rates}, 0.0, grid,
                         {"abstol": 1e-12, "reltol": 1e-10, "max_num_steps": 200000})


def slowest_rate(k1, k2):
    """Slowest decay rate of (15) linearised at the origin, for the gain k1."""
    x = ca.SX.sym("x", 3)
    rates = ca.vertcat(*G.closed_loop(x[0], x[1], x[2], 0.0, 0.0, k1, k2))
    A = np.array(ca.Function("A", [x], [ca.jacobian(rates, x)])(np.zeros(3)))
    return -np.max(np.linalg.eigvals(A).real)


def run(x0, vt, k1, k2, saturated):
    t_end = 40.0 / slowest_rate(k1, k2) + (2.0 * x0[0] / V_MAX if saturated else 0.0)
    X = np.array(integrator(saturated)(x0=x0, p=[vt, k1, k2, t_end])["xf"])
    X = np.hstack([np.reshape(x0, (4, 1)), X])
    V = np.array(G.lyapunov_closed_loop(X[0], X[1], X[2], X[3], vt, k1, k2)[0]).ravel()
    return X, V


def check_convergence(x0, vt, k1, k2, saturated):
    X, V = run(x0, vt, k1, k2, saturated)
    assert np.all(np.isfinite(X))
    assert np.max(np.diff(V)) <= 1e-9 * V[0], "V increased"
    assert np.max(np.abs(X[:3, -1])) < 1e-3, f"not converged: {X[:3, -1]}"
    return X


cases = dict(
    e0=st.floats(0.2, 20.0), alpha0=ANGLE, theta0=ANGLE, sigma0=ANGLE,
    vt=st.floats(0.0, 1.5), k1=st.floats(0.2, 2.0), ratio=st.floats(1.0, 4.0),
)


@settings(max_examples=examples(60), deadline=None)
@given(**cases)
def test_unsaturated_converges(e0, alpha0, theta0, sigma0, vt, k1, ratio):
    check_convergence([e0, alpha0, theta0, sigma0], vt, k1, ratio * k1, saturated=False)


@settings(max_examples=examples(60), deadline=None)
@given(**cases)
def test_saturated_converges(e0, alpha0, theta0, sigma0, vt, k1, ratio):
    X = check_convergence([e0, alpha0, theta0, sigma0], vt, k1, ratio * k1, saturated=True)
    # The limits hold along the whole run.
    v, omega = G.control_law(X[0], X[1], X[2], X[3], vt, k1, ratio * k1)
    v, omega, _ = G.saturate(v, omega, V_MAX, OMEGA_MAX)
    assert np.all(np.abs(np.array(v)) <= V_MAX * (1 + 1e-12))
    assert np.all(np.abs(np.array(omega)) <= OMEGA_MAX * (1 + 1e-12))


def test_saturation_is_a_time_change():
    """A common factor lambda changes the speed along the path, not the path:
    the saturated run at time t is the unsaturated run at s(t) = int lambda dt."""
    x0, vt, k1, k2 = [8.0, 1.0, -1.2, 0.3], 1.2, 0.5, 1.0
    x = ca.SX.sym("x", 5)  # e, alpha, theta_e, sigma, s
    v, omega = G.control_law(x[0], x[1], x[2], x[3], vt, k1, k2)
    v_sat, omega_sat, lam = G.saturate(v, omega, V_MAX, OMEGA_MAX)
    sat_rates = ca.vertcat(*G.open_loop(x[0], x[1], x[2], v_sat, omega_sat), lam)
    free_rates = ca.vertcat(*G.open_loop(x[0], x[1], x[2], v, omega))
    times = np.linspace(0.0, 30.0, 301)[1:]
    opts = {"abstol": 1e-12, "reltol": 1e-11}
    sat = np.array(ca.integrator("s", "cvodes", {"x": x, "ode": sat_rates}, 0.0, times, opts)(x0=x0 + [0.0])["xf"])
    assert np.min(sat[4]) > 0 and sat[4, -1] < times[-1]  # the saturation was active
    free = np.array(ca.integrator("f", "cvodes", {"x": x[:4], "ode": free_rates}, 0.0, sat[4], opts)(x0=x0)["xf"])
    np.testing.assert_allclose(sat[:4], free, atol=1e-7)
