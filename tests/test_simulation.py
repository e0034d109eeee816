"""Closed-loop episodes with perfect sensing: the default scenario meets its
requirements, and the paper's literal labelling does not intercept."""

import numpy as np
import pytest

from interception import generated as G
from interception.simulation import simulation
from interception.simulation import scenarios
from interception.simulation.simulation import PerfectSensing
from interception.people.walkers import StraightWalker


@pytest.fixture(scope="module")
def default():
    return simulation.simulate(scenarios.get(scenarios.DEFAULT))


def test_default_scenario_is_not_trivial(default):
    s = default.scenario
    start = np.array(s.robot_start[:2])
    p0, velocity = s.walker.state(0.0)
    direction = velocity / np.linalg.norm(velocity)
    # The person's path passes at least 2 m from the robot (not walking at it) ...
    offset = start - p0
    assert abs(offset[0] * direction[1] - offset[1] * direction[0]) >= 2.0
    # ... and the robot has to turn by at least 45 degrees.
    assert np.max(np.abs(default.pose[:, 2] - default.pose[0, 2])) >= np.deg2rad(45)


def test_default_scenario_is_intercepted_head_on(default):
    m = default.metrics
    assert m["intercepted"]
    assert abs(m["approach_angle_error_deg"]) < 10.0
    assert m["min_distance_m"] >= m["d_stop_m"] - 0.05
    assert abs(m["heading_error_deg"]) < 1.0


def test_stationary_person_is_reached_and_faced():
    m = simulation.simulate(scenarios.get("stationary")).metrics
    assert m["intercepted"] and m["approach_angle_error_deg"] is None
    assert m["min_distance_m"] >= m["d_stop_m"] - 0.05
    assert abs(m["heading_error_deg"]) < 1.0


def test_paper_labels_do_not_intercept(default):
    """Regression for the labelling erratum: with eqs. (11)-(12) as printed the
    robot does not reach the stand-off from the specified angle.

    On the default scenario with the camera and the EKF, and with the paper's
    whole design (its labels, its goal, its fixed horizon) even with perfect
    sensing. With perfect sensing and only the labels swapped, the stand-off
    goal and the stop band absorb part of the error on the default scenario
    (it arrives 11 deg off, against 0.0); the witness where it does not is the
    walker from (12, 8) heading -125 deg, and over eight crossing geometries
    the swapped labels arrive an order of magnitude further off the angle."""
    s = default.scenario
    paper = s.controller.replace(labels="paper")
    assert simulation.simulate(s, sensing=s.sensing()).metrics["intercepted"]
    assert not simulation.simulate(s, paper, sensing=s.sensing()).metrics["intercepted"]
    literal = paper.replace(goal="person", horizon_mode="fixed", horizon=50)
    assert not simulation.simulate(s, literal).metrics["intercepted"]

    def errors(labels):
        out = []
        for (x, y), heading in GEOMETRIES:
            walker = StraightWalker(start=(x, y), heading=np.deg2rad(heading), speed=1.2)
            m = simulation.simulate(s.replace(walker=walker), s.controller.replace(labels=labels)).metrics
            arrived = m["approach_angle_error_deg"] is not None
            out.append((m["intercepted"], abs(m["approach_angle_error_deg"]) if arrived else 180.0))
        return np.array(out)

    consistent, swapped = errors("consistent"), errors("paper")
    assert consistent[:, 0].all() and np.max(consistent[:, 1]) < 1.0
    assert not swapped[GEOMETRIES.index(((12, 8), -125)), 0]
    assert np.mean(swapped[:, 1]) > 10 * np.mean(consistent[:, 1])


#: Walkers crossing the robot's front from both sides (start, heading in deg).
GEOMETRIES = [((9, 8), -125), ((12, 5), -150), ((11, 6), -135), ((12, 8), -125),
              ((10, 4), -160), ((10, -4), 160), ((12, -5), 150), ((9, -8), 125)]


def test_lyapunov_function_decreases_while_the_goal_is_at_rest(default):
    """With the time-to-go horizon the goal of a constant-velocity walker
    moves slowly in F_W (at v_t (1 + dtau/dt), about 0.11 m/s); V of eq. (17)
    then decreases along the approach, up to the drift of the goal between
    samples."""
    approach = default.mode == "approach"
    V = default.V[approach]
    assert V[-1] < 0.01 * V[0]
    assert np.max(np.diff(V)) < 1e-3 * V[0]


def test_perfect_sensing_is_the_relative_state():
    pose, person, velocity = (1.0, -2.0, 0.7), (4.0, 3.0), (0.5, -1.0)
    est = PerfectSensing().estimate(0.0, pose, person, velocity, (0.0, 0.0), 0.02)
    xi = np.array(G.relative_state(*pose, *person, *velocity)).ravel()
    np.testing.assert_array_equal(est, xi)
    # An independent check: rotate the world offset into the robot frame.
    c, s = np.cos(pose[2]), np.sin(pose[2])
    R = np.array([[c, -s], [s, c]])
    np.testing.assert_allclose(est[:2], R.T @ (np.array(person) - pose[:2]), rtol=1e-14)
    np.testing.assert_allclose(est[2:], R.T @ np.array(velocity), rtol=1e-14)


def test_episode_stops_at_the_time_limit():
    s = scenarios.get("straight")
    ep = simulation.simulate(s, duration=1.0)
    assert ep.t[-1] == pytest.approx(1.0) and not ep.metrics["arrived"]


def test_paper_goal_leaves_the_angle_uncontrolled():
    """Erratum "goal": along the closed loop (15) for a fixed goal, theta_e is
    still large when e first reaches d_stop = 1 m (where the paper's robot stops
    short of its goal, the person) and vanishes only as e -> 0 (where the
    stand-off goal puts the stop). The simulated default scenario shows the same."""
    import casadi as ca

    x = ca.SX.sym("x", 3)
    rates = ca.vertcat(*G.closed_loop(x[0], x[1], x[2], 0.0, 1.2, 1.5, 6.0))
    grid = np.linspace(0, 20, 4001)[1:]
    X = np.array(ca.integrator("cl", "cvodes", {"x": x, "ode": rates}, 0, grid,
                               {"abstol": 1e-12, "reltol": 1e-10})(x0=[10.0, 0.3, 0.8])["xf"])
    at_stop = np.argmax(X[0] <= 1.0)
    assert abs(X[2, at_stop]) > 0.1
    assert np.max(np.abs(X[:, -1])) < 1e-6

    s = scenarios.get(scenarios.DEFAULT)
    ours = simulation.simulate(s).metrics
    paper = simulation.simulate(s, s.controller.replace(goal="person", horizon_mode="fixed", horizon=50)).metrics
    assert abs(paper["approach_angle_error_deg"]) > 5.0 > 1.0 > abs(ours["approach_angle_error_deg"])
