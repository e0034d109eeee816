"""Arriving from the far side of the person: the goal led round them (generated
``detour_standoff_point``, derivations/prediction.py).

* The defect: ``simulate --perfect-sensing --beta 3.14159 --speed 0.4`` (and 0.6)
  arrived 69 deg (84 deg) off the approach angle, the robot passing the person
  within the stop band on its way to the stand-off point behind them.
* The generated point against its geometry: the stand-off point in the inner cone,
  on the circle of radius 2 d beyond it, pi/4 closer to the ray than the robot,
  the heading the circle's tangent towards the ray, and no leap straight opposite.
* Over approach angles, walking speeds and start poses (hypothesis): every person
  walking at 0.4-0.6 m/s is intercepted with perfect sensing (``bench/approach_angle_sweep.py``:
  400 of 400 random draws; 338 before), and the robot's own motion never brings it within d_stop.
* Where it acts: only where the straight path to the ray's point at 2 d would cut inside that
  circle; elsewhere the goal is the blended stand-off point bit for bit. Going round, the
  desired heading keeps the person within a right angle of it.
"""

import json

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples

from interception import generated as G
from interception.batch import batch
from interception.cli import main
from interception.control.controller import ControllerConfig
from interception.people.walkers import StraightWalker
from interception.simulation.scenarios import SCENARIOS, Scenario

D = 1.1  # d_stop + stop_margin, the stand-off distance of the goal
LEAD = np.pi / 4


@pytest.mark.parametrize("speed", ["0.4", "0.6"])
def test_cli_from_behind_holds_the_angle(capsys, speed):
    """Before: arrived at 9.22 s 69.4 deg off (0.4 m/s) and 84 deg off (0.6 m/s)."""
    assert main(["simulate", "--perfect-sensing", "--beta", "3.14159", "--speed", speed, "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["intercepted"], report
    assert abs(report["approach_angle_error_deg"]) < 5.0
    assert report["min_distance_robot_moving_m"] >= report["d_stop_m"]


@pytest.mark.parametrize("perfect", [True, False])
def test_from_behind_the_straight_walker_from_every_start(perfect):
    """The straight walker at 0.4 and 0.6 m/s, beta = pi, from four start poses round them:
    before, every one arrived 32-88 deg off (perfect sensing), and none was intercepted with
    the camera. (At 0.8 m/s, v_plan, the perfect robot arrives 21 deg off: the results chapter.)"""
    starts = [(0.0, 0.0, 0.0), (3.0, -2.0, 1.0), (12.0, 2.0, 2.5), (2.0, 9.0, -0.5)]
    tasks = []
    for speed in (0.4, 0.6):
        for start in starts:
            s = SCENARIOS["straight"].with_speed(speed).replace(robot_start=start)
            tasks.append(batch.Task(s, s.controller.replace(beta=np.pi), perfect))
    results = batch.run(tasks)
    assert all(r["intercepted"] for r in results), [(r["failure"], r["approach_angle_error_deg"]) for r in results]
    assert min(r["min_distance_robot_moving_m"] for r in results) >= 1.0


def test_a_slow_walker_met_from_behind_fails_where_the_walking_weight_fades():
    """The straight walker at 0.4 m/s, exactly 2 v_walk_min, where the walking direction's
    weight reaches 1, from the four starts, beta = pi, camera seeds 0-9: the camera's noise in
    the estimated speed dips it below, and the goal blends towards the line of sight's stand-off
    point, in front of a person approached from the front. Measured: 31 of 40, every miss more
    than 120 deg off; with v_walk_min = 0.15 (0.4 m/s at 2.7 v_walk_min) 39 of 40."""
    starts = [(0.0, 0.0, 0.0), (3.0, -2.0, 1.0), (12.0, 2.0, 2.5), (2.0, 9.0, -0.5)]
    met = {}
    for v_walk_min in (0.2, 0.15):
        tasks = []
        for seed in range(10):
            for start in starts:
                s = SCENARIOS["straight"].with_speed(0.4).replace(robot_start=start, seed=seed)
                tasks.append(batch.Task(s, s.controller.replace(beta=np.pi, v_walk_min=v_walk_min), False))
        results = batch.run(tasks)
        assert min(r["min_distance_robot_moving_m"] for r in results) >= 1.0
        met[v_walk_min] = [r for r in results if r["intercepted"]]
        misses = [r for r in results if not r["intercepted"]]
        if v_walk_min == 0.2:
            assert misses and all(abs(r["approach_angle_error_deg"]) > 120 for r in misses), misses
    assert len(met[0.15]) >= len(met[0.2]) + 5, (len(met[0.15]), len(met[0.2]))


def _detour(phi, r=1.5, sigma_walk=0.4, w=1.0, view=np.pi):
    """The generated point and headings for the robot at angle phi from the arrival ray,
    seen from the person at distance r: the person at xi in F_R; a camera seeing to ``view``."""
    bearing = sigma_walk + phi  # the line of sight's direction: the robot at bearing + pi from the person
    xi = r * np.array([np.cos(bearing), np.sin(bearing)])
    s1, s2, sigma, turn = (float(o) for o in G.detour_standoff_point(*xi, sigma_walk, bearing, w, D, view))
    return xi, np.array([s1, s2]), sigma, turn


@pytest.mark.parametrize("phi", [0.0, 0.1, -0.2, 0.3 * LEAD * 0.99])
@pytest.mark.parametrize("w", [0.0, 0.4, 1.0])
def test_within_the_inner_cone_it_is_the_stand_off_point(phi, w):
    xi, s, sigma, turn = _detour(phi, w=w)
    s1, s2, sigma0 = (float(o) for o in G.blended_standoff_point(*xi, 0.4, 0.4 + phi, w, D))
    assert s == pytest.approx([s1, s2], abs=1e-12) and sigma == pytest.approx(sigma0, abs=1e-12)
    assert turn == 0.0


@pytest.mark.parametrize("phi", [2.2, -2.2, 1.8, -2.5])
def test_on_the_far_side_it_goes_round_on_the_circle(phi):
    """Near the person (within 2 d), |phi| >= 2 pi/4 short of the tie: the goal is on the circle of
    radius 2 d, pi/4 closer to the ray than the robot, on the robot's side, and the desired heading
    is the circle's tangent, in the sense that brings the robot towards the ray."""
    sigma_walk = 0.4
    xi, s, _, turn = _detour(phi, r=1.5, sigma_walk=sigma_walk)
    offset = s - xi  # from the person to the goal
    ray = -np.array([np.cos(sigma_walk), np.sin(sigma_walk)])  # from the person to the stand-off point
    angle = np.arctan2(ray[0] * offset[1] - ray[1] * offset[0], ray @ offset)
    assert np.hypot(*offset) == pytest.approx(2 * D, abs=1e-12)
    assert angle == pytest.approx(np.sign(phi) * (abs(phi) - LEAD), abs=1e-12)
    heading = np.array([np.cos(sigma_walk + turn), np.sin(sigma_walk + turn)])
    assert heading @ offset == pytest.approx(0.0, abs=1e-12)  # along the tangent
    # moving along it takes the goal's angle from the ray towards 0
    ahead = offset + 1e-6 * heading
    assert abs(np.arctan2(ray[0] * ahead[1] - ray[1] * ahead[0], ray @ ahead)) < abs(angle)


def test_far_from_the_person_the_radius_is_the_stand_off_distance():
    """Beyond 3 R = 6.6 m the goal keeps the distance d: there is room to turn onto the ray."""
    xi, s, _, _ = _detour(2.0, r=7.0)
    assert np.hypot(*(s - xi)) == pytest.approx(D, abs=1e-12)


def test_no_leap_straight_opposite_the_ray():
    """The two ways round meet at phi = pi: the goal and its heading are continuous there
    (either way alone would put the goal 3.1 m from the other's)."""
    phis = np.pi + np.linspace(-0.6, 0.6, 2401)
    points, headings = [], []
    for phi in phis:
        _, s, sigma, _ = _detour(float(np.angle(np.exp(1j * phi))), r=1.5)
        points.append(s)
        headings.append(sigma)
    steps = np.hypot(*np.diff(np.array(points), axis=0).T)
    assert np.max(steps) < 0.01  # 5e-4 rad apart: the slope below 20 m/rad
    turns = np.abs(np.angle(np.exp(1j * np.diff(headings))))
    assert np.max(turns) < 0.01


# ---------------------------------------------------------------- over beta, speed and start pose
def _walker(speed, beta, distance, bearing, heading, facing, seed=0):
    start = distance * np.array([np.cos(bearing), np.sin(bearing)])
    return Scenario("round", "", (0.0, 0.0, facing),
                    StraightWalker(start=tuple(start), heading=heading, speed=speed),
                    ControllerConfig(beta=beta), duration=60.0, seed=seed)


ANY = dict(
    speed=st.floats(0.4, 0.6),
    beta=st.floats(-np.pi, np.pi),
    distance=st.floats(5.0, 10.0),
    bearing=st.floats(-np.pi, np.pi),
    heading=st.floats(-np.pi, np.pi),
    facing=st.floats(-np.pi, np.pi),
)


@settings(max_examples=examples(20), deadline=None)
@given(**ANY)
def test_every_approach_angle_is_held_perfect(speed, beta, distance, bearing, heading, facing):
    """Perfect sensing: intercepted (arrived within 15 deg of beta, facing the person), the robot's
    own motion never within d_stop (``bench/approach_angle_sweep.py``: 400 of 400, 338 before)."""
    [r] = batch.run([(s := _walker(speed, beta, distance, bearing, heading, facing), s.controller, True)])
    assert r["intercepted"], r
    assert r["min_distance_robot_moving_m"] >= s.controller.d_stop


@settings(max_examples=examples(10), deadline=None)
@given(**ANY, seed=st.integers(0, 1000))
def test_every_approach_is_safe_with_the_camera(speed, beta, distance, bearing, heading, facing, seed):
    """Camera and EKF: the robot arrives (or stands, having lost the track) and its own motion never
    brings it within 0.95 d_stop, whatever beta (``bench/approach_angle_sweep.py --camera``: intercepted
    345 of 400, 256 before; the misses arrive from the side, 15-30 deg off, see the results chapter)."""
    s = _walker(speed, beta, distance, bearing, heading, facing, seed)
    [r] = batch.run([(s, s.controller, False)])
    assert r["arrived"] or r["failure"] == "lost track", r
    assert r["min_distance_robot_moving_m"] is None or r["min_distance_robot_moving_m"] >= 0.95 * s.controller.d_stop


# ---------------------------------------------------------------- where it acts, and the person in view
@pytest.mark.parametrize("phi, r", [(0.5, 3.0), (1.2, 7.0), (-1.4, 9.0), (1.5, 20.0), (-0.9, 4.0), (2.0, 7.0)])
@pytest.mark.parametrize("w", [0.6, 1.0])
def test_where_the_straight_path_clears_the_circle_it_is_the_stand_off_point_exactly(phi, r, w):
    """On the arrival side of the line across the ray through its point at R = 2 d (there the
    straight path to that point keeps R from the person), and beyond 3 R, the goal, its heading
    and the turn are blended_standoff_point's, bit for bit: the default scenario's person met at
    beta = 1 (before: 7 of 10, two 16-18 deg off, 8.5 s without the person in view) is met as
    without the detour, and two filters equal to 1e-16 keep equal commands."""
    sigma_walk = 0.4
    bearing = sigma_walk + phi
    xi = r * np.array([np.cos(bearing), np.sin(bearing)])
    s1, s2, sigma, turn = (float(o) for o in G.detour_standoff_point(*xi, sigma_walk, bearing, w, D, np.pi))
    b1, b2, b_sigma = (float(o) for o in G.blended_standoff_point(*xi, sigma_walk, bearing, w, D))
    assert (s1, s2, sigma, turn) == (b1, b2, b_sigma, 0.0)


def test_the_default_person_met_from_the_side_is_met_as_without_the_detour():
    """The default scenario at beta = 1 rad starts the robot 109 deg from the arrival ray, far out:
    the straight path to the ray's point at 2 d would pass 1.9 d from the person, outside the circle."""
    from interception.simulation import scenarios
    base = scenarios.get(scenarios.DEFAULT)
    [r] = batch.run([(base.replace(seed=8), base.controller.replace(beta=1.0), False)])
    assert r["intercepted"], r
    assert r["track_lost_s"] <= 0.2


@settings(max_examples=examples(200), deadline=None)
@given(r=st.floats(1.2, 2 * D), phi=st.floats(np.pi / 2, np.pi - np.pi / 16), side=st.sampled_from([-1, 1]),
       sigma_walk=st.floats(-np.pi, np.pi))
def test_going_round_the_person_stays_within_a_right_angle_of_the_heading(r, phi, side, sigma_walk):
    """Within R of the person and beyond a right angle from the ray the detour acts in full: the
    desired heading (the circle's tangent, bent towards the person where it would leave them more
    than pi/2 off) keeps them within pi/2 of it, inside the camera's view (pan +-170 deg, 60 deg
    of image) with a wide margin."""
    _, _, sigma, _ = _detour(side * phi, r=r, sigma_walk=sigma_walk)
    bearing = sigma_walk + side * phi
    assert abs(float(np.angle(np.exp(1j * (bearing - sigma))))) <= np.pi / 2 + 1e-9


def test_the_bend_towards_the_person_is_continuous():
    """Along a ring just outside the circle, the heading moves little for a small step round."""
    phis = np.linspace(0.5, np.pi - np.pi / 16, 4001)
    headings = [_detour(float(phi), r=2.6)[2] for phi in phis]
    assert np.max(np.abs(np.angle(np.exp(1j * np.diff(headings))))) < 0.01


@settings(max_examples=examples(200), deadline=None)
@given(r=st.floats(1.2, 2 * D), phi=st.floats(np.pi / 2, np.pi - np.pi / 16), side=st.sampled_from([-1, 1]),
       sigma_walk=st.floats(-np.pi, np.pi), view=st.floats(0.05, np.pi))
def test_going_round_the_person_keeps_them_within_half_the_view(r, phi, side, sigma_walk, view):
    """The bend follows the camera (the controller's ``view_limit``): where the detour acts in full,
    the desired heading keeps the person within view_limit / 2 of it (pi/2 for the default camera,
    19.6 deg for a fixed camera of 90 deg), the other half being the margin for the robot's heading."""
    _, _, sigma, _ = _detour(side * phi, r=r, sigma_walk=sigma_walk, view=view)
    bearing = sigma_walk + side * phi
    assert abs(float(np.angle(np.exp(1j * (bearing - sigma))))) <= view / 2 + 1e-9


@pytest.mark.parametrize("view", [np.radians(39.3), 1.5, 2.5])
def test_the_bend_for_a_narrow_camera_is_continuous(view):
    """Along a ring just outside the circle, the heading moves little for a small step round."""
    phis = np.linspace(0.5, np.pi - np.pi / 16, 4001)
    headings = [_detour(float(phi), r=2.6, view=view)[2] for phi in phis]
    assert np.max(np.abs(np.angle(np.exp(1j * np.diff(headings))))) < 0.01


def test_the_default_camera_bends_as_the_constant_bend():
    """At view_limit = pi (the default camera, and perfect sensing) the bend is the constant one it
    replaces: from pi/2, in full at 3 pi/4, its cosine 0 and its width in cos 1/sqrt(2) exactly in
    doubles too (the weight -sqrt(2) cos(angle) as before, bit for bit)."""
    import math
    import sympy as sp
    from derivations import prediction as P
    assert P.detour_view_bend.subs(P.view_limit, sp.pi) == sp.pi / 2
    assert P.detour_view_full.subs(P.view_limit, sp.pi) == 3 * sp.pi / 4
    cos_bend, width = (sp.lambdify(P.view_limit, q, "math")(math.pi) for q in (P._cos_bend, P._bend_width))
    assert cos_bend == 0.0 and width == math.sqrt(2) / 2


# ---------------------------------------------------------------- a camera that does not see all round
STARTS = [(0.0, 0.0, 0.0), (3.0, -2.0, 1.0), (12.0, 2.0, 2.5), (2.0, 9.0, -0.5)]


def _narrow(fov_deg, speed, start, seed=0):
    """The straight walker met at beta = pi (from behind) by a robot with a fixed camera of
    ``fov_deg`` (no pan): view_limit = fov / 2 - one frame's turn, 39.3 deg for 90 deg."""
    from interception.simulation.camera import CameraConfig
    s = SCENARIOS["straight"].with_speed(speed).replace(robot_start=start, seed=seed)
    s = s.replace(estimation=s.estimation.replace(camera=CameraConfig(pan_limit=0.0, fov=np.radians(fov_deg))))
    return batch.Task(s, s.controller.replace(beta=np.pi), False)


def _out_of_view_while_going_round(task, episode):
    """Seconds in which the true bearing is beyond the controller's view_limit while the detour
    acts (its turn non-zero on the estimate the controller gets), before the arrival."""
    from interception.simulation.camera import view_limit
    c = task.config
    limit = min(c.view_limit, view_limit(task.scenario.estimation.camera, c.omega_max))
    end = episode.arrival_index if episode.arrival_index is not None else len(episode.t)
    out = 0
    for k in range(end):
        xi1, xi2, vx, vy = episode.estimate[k]
        _, bearing, _, sigma_walk, _ = (float(q) for q in G.error_coordinates(xi1, xi2, vx, vy, c.beta))
        w = float(G.walking_weight(vx, vy, c.v_walk_min))
        turn = float(G.detour_standoff_point(xi1, xi2, sigma_walk, bearing, w, c.d_stop + c.stop_margin, limit)[3])
        out += turn != 0 and abs(episode.bearing[k]) > limit
    return out * c.T


@pytest.mark.parametrize("fov", [90.0, 120.0])
def test_a_narrow_camera_keeps_the_track_going_round(fov):
    """A fixed camera of 90 or 120 deg, the straight walker at 0.4 and 0.6 m/s from four start poses,
    met from behind: every episode arrives, the track is never lost (the track gate stands the robot
    where the person's bearing leaves view_limit, one frame's turn inside the image) and the robot's
    own motion keeps outside d_stop. Measured: 4 and 5 of 8 intercepted (10 and 11 of 16 over seeds
    0 and 1; 8 of 8 and 14 of 16 with the default camera), the misses 100-145 deg off."""
    tasks = [_narrow(fov, speed, start) for speed in (0.4, 0.6) for start in STARTS]
    results = batch.run(tasks)
    assert all(r["arrived"] for r in results), [r["failure"] for r in results]
    assert all(r["track_lost_s"] == 0.0 for r in results)
    assert min(r["min_distance_robot_moving_m"] for r in results) >= 1.0


@pytest.mark.xfail(strict=True, reason="open: going round with a fixed camera of 90 deg the person is beyond "
                   "view_limit for 8.7 s in these 8 episodes (8.0 s with the bend at pi/2), 4 intercepted: "
                   "the robot's heading follows its goal, pi/4 ahead on the circle, not the bent desired heading")
def test_a_narrow_camera_keeps_the_person_in_view_going_round():
    """The aim: while the detour acts the person's true bearing stays within view_limit, and the
    episode intercepts (fixed camera of 90 deg, straight walker at 0.4 and 0.6 m/s, beta = pi)."""
    tasks = [_narrow(90.0, speed, start) for speed in (0.4, 0.6) for start in STARTS]
    episodes = batch.run_batch(tasks, rows=True)
    results = batch.run(tasks)
    assert all(r["intercepted"] for r in results)
    assert all(_out_of_view_while_going_round(t, e) == 0.0 for t, e in zip(tasks, episodes))
