"""The python-control systems: the interconnection reproduces the simulator,
and the linearisation of eq. (15) gives the local poles.

Tolerance of the reproduction, 1e-9: the interconnection runs the same
generated functions in the same step order as :func:`simulation.simulate`
(robot sampled exactly, person halting at the arrival, stop latched); only
the grouping of floating-point operations could differ (the controller is one
composed casadi Function there, separate calls here), which a stable loop keeps
at rounding level. A difference above 1e-9 is a different loop, not rounding.
"""

import math

import casadi as ca
import control as ct
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples

from interception.control import policy
from interception.simulation import simulation
from interception.simulation import scenarios
from interception.batch import batch
from interception.batch import systems
from interception import generated as G
from interception.simulation.sensing import CameraEKF

TOLERANCE = 1e-9


def rows(response, n):
    y = dict(zip(response.output_labels, response.outputs))

    def block(*names):
        return np.column_stack([y[k][:n] for k in names])
    return {"pose": block("x", "y", "theta"), "person": block("x_t", "y_t"),
            "estimate": block(*systems.ESTIMATE), "command": block("v", "omega"), "mode": y["mode"][:n]}


def assert_reproduces(response, episode):
    got = rows(response, len(episode.t))
    for name in ("pose", "person", "estimate", "command"):
        difference = np.max(np.abs(got[name] - getattr(episode, name)))
        assert difference <= TOLERANCE, (name, difference)
    modes = np.array(policy.MODES)[got["mode"].astype(int)]
    assert (modes == episode.mode).all()


@pytest.mark.parametrize("name", ["straight", "stationary"])
def test_interconnection_reproduces_the_simulator_with_perfect_sensing(name):
    scenario = scenarios.get(name)
    episode = simulation.simulate(scenario)
    assert episode.metrics["intercepted"] and episode.arrival_index is not None  # the halt and the latch are in
    assert_reproduces(systems.simulate(scenario), episode)


def test_interconnection_with_the_estimator_reproduces_camera_ekf():
    """A noise-free camera that never misses, at 15 Hz: the estimator system fed
    with the camera's frame schedule equals CameraEKF in the simulator (the
    constant-velocity EKF, the estimator system's; another model is refused)."""
    s = scenarios.get("straight")
    e = s.estimation.replace(model="cv")
    with pytest.raises(ValueError, match="estimation model must be 'cv' for the estimator system"):
        systems.closed_loop(s.replace(estimation=e.replace(model="imm")), estimated=True)
    estimation = e.replace(noise_from_camera=False, camera=e.camera.replace(
        sigma_depth0=0.0, depth_fraction=0.0, sigma_bearing=1e-300, p_miss=0.0, p_outlier=0.0))
    s = s.replace(estimation=estimation)
    sensing = CameraEKF(estimation, seed=0)
    episode = simulation.simulate(s, sensing=sensing)
    counts = sensing.camera.counts
    assert counts["frames"] == counts["detections"] > 50  # every frame saw the person
    steps = int(round(s.duration / s.controller.T))
    detected = batch.frame_steps(s.controller.T, estimation.camera.rate, steps + 1).copy()
    detected[0] = True  # the lock-on
    response = systems.simulate(s, estimated=True, detected=detected)
    assert_reproduces(response, episode)


def test_continuous_robot_integrates_to_the_exact_step():
    """The continuous robot (rates from the generated step) under a constant
    command, integrated by solve_ivp to 1e-11, lands on unicycle_step."""
    robot = systems.robot()
    start, command, seconds = (1.0, -2.0, 0.3), (0.8, 0.6), 7.0
    t = np.linspace(0.0, seconds, 50)
    response = ct.input_output_response(robot, t, np.tile(np.reshape(command, (2, 1)), (1, t.size)), start,
                                        solve_ivp_kwargs={"rtol": 1e-11, "atol": 1e-12})
    exact = [float(o) for o in G.unicycle_step(*start, *command, seconds)]
    assert np.max(np.abs(response.outputs[:, -1] - exact)) < 1e-8


def casadi_poles(k1, k2, vt_norm, sigma):
    e, alpha, theta_e = (ca.SX.sym(n) for n in systems.ERRORS)
    rates = ca.vertcat(*G.closed_loop(e, alpha, theta_e, sigma, vt_norm, k1, k2))
    J = ca.Function("J", [e, alpha, theta_e], [ca.jacobian(rates, ca.vertcat(e, alpha, theta_e))])
    return np.sort_complex(np.linalg.eigvals(np.array(J(0, 0, 0))))


@settings(max_examples=examples(40))
@given(st.floats(0.2, 5.0), st.floats(0.2, 10.0), st.floats(0.0, 2.0), st.floats(-math.pi, math.pi))
def test_local_poles_are_the_eigenvalues_of_the_jacobian(k1, k2, vt_norm, sigma):
    """control.linearize (forward differences, step 1e-6) against casadi's exact
    Jacobian of the generated closed_loop at the origin: the difference is the
    finite-difference error, step x curvature, below 1e-4 for these gains."""
    poles = systems.local_poles(k1, k2, vt_norm, sigma)
    exact = casadi_poles(k1, k2, vt_norm, sigma)
    assert np.max(np.abs(poles - exact)) < 1e-4, (poles, exact)
    assert np.max(exact.real) < 0  # locally exponentially stable for any positive gains


def test_default_poles():
    poles = systems.local_poles()
    assert np.allclose(poles, casadi_poles(1.5, 6.0, 1.2, 0.0), atol=1e-5)
    assert np.all(poles.real < -2.9)


def test_bad_gains_are_refused():
    with pytest.raises(ValueError, match="k1 must be a finite number > 0"):
        systems.local_poles(k1=0.0)
    with pytest.raises(ValueError, match="vt_norm must be a finite number >= 0"):
        systems.local_poles(vt_norm=-1.0)
    with pytest.raises(ValueError, match="dt must be a sampling period"):
        systems.person(scenarios.get("straight").walker, dt=None, halt=True)


def test_parts_have_named_signals_for_interconnect():
    loop = systems.closed_loop(scenarios.get("straight"))
    assert loop.dt == 0.02
    assert {s.name for s in loop.syslist} == {"robot", "person", "controller", "sensing"}
    assert loop.output_labels[:3] == ["x", "y", "theta"]
