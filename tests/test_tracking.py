"""Tracking you can trust: the track's state reaches the controller, no phantom
track drives the robot, the camera keeps the person in view, a person who stops
is not lost, and a fresh filter has no track.

Each of the first tests reproduces a failure of the camera-and-filter loop
(blind driving on a stale prediction, a phantom track after a dropout, false
detections admitted after a gap, the camera swinging the long way round, a
person who stops lost at the arrival, a fresh filter that looks like a person
standing on the robot); the last ones hold the safety targets over seeds,
dropouts, false-detection rates and persons who stop abruptly, on the batch
engine (equal to the Python path, tests/test_batch.py).
"""

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import interception
from interception.simulation import metrics
from interception.simulation import simulation
from interception.simulation import scenarios
from interception.batch import batch
from interception import build
from interception.simulation.camera import Camera, CameraConfig, pan_target
from interception.control.controller import ControllerConfig, InterceptionController
from interception.estimation.ekf import NO_TRACK, FilterConfig, TargetEKF
from interception.simulation.sensing import CameraEKF, EstimationConfig
from interception.people.walkers import StopAndGoWalker

SAFE = 0.05  # the closest approach by the robot's own motion may fall this far below d_stop, m


@pytest.fixture(scope="module")
def engine():
    return "compiled" if build.compiler() else "vm"


def occluded(scenario, *windows):
    e = scenario.estimation
    return scenario.replace(estimation=e.replace(camera=e.camera.replace(occlusions=tuple(windows))))


def assert_safe(m, d_stop=1.0):
    moving = m["min_distance_robot_moving_m"]
    assert moving is None or moving >= d_stop - SAFE, m
    assert m["blind_driving_s"] == 0, m


# ---------------------------------------------------------------- 1. blind driving
def coasted(seconds, T=0.02):
    """A confirmed track of a walker, then ``seconds`` without detections."""
    ekf = TargetEKF(FilterConfig(measurement="cartesian"))
    for k in range(10):
        ekf.predict(0.0, 0.0, T)
        ekf.update([6.0 - 1.2 * k * T, 2.0], 0.01 * np.eye(2))
    assert ekf.confirmed
    for _ in range(int(round(seconds / T))):
        ekf.predict(0.0, 0.0, T)
    return ekf


def test_a_coasting_track_is_stale_and_the_controller_stands():
    ekf = coasted(10.0)
    assert not ekf.confirmed and ekf.sigma_pos > 5.0  # the estimate is no longer worth driving on
    controller = InterceptionController(ControllerConfig())
    cmd = controller(*ekf.estimate(), **ekf.track())
    assert cmd.v == 0.0 and cmd.mode == "reacquire"
    # a fresh confirmed track of the same estimate drives
    assert InterceptionController(ControllerConfig())(*ekf.estimate()).v != 0


@pytest.mark.parametrize("age, sigma, confirmed, moves", [
    (0.0, 0.1, True, True), (0.2, 0.1, True, True), (0.6, 0.1, True, False), (0.0, 1.2, True, False),
    (0.0, 0.1, False, False), (NO_TRACK, NO_TRACK, False, False)])
def test_the_track_gate_thresholds(age, sigma, confirmed, moves):
    cmd = InterceptionController()(6.0, 3.0, 0.0, -1.2, track_age=age, track_confirmed=confirmed, sigma_pos=sigma)
    assert (cmd.v > 0) == moves
    assert cmd.mode == ("approach" if moves else "reacquire")


def test_the_speed_falls_with_the_track_age_by_a_common_factor():
    """Between max_track_age / 2 and max_track_age the command is scaled, not
    reshaped: v / omega stays that of the fresh track (so V_dot keeps its sign)."""
    fresh = InterceptionController()(6.0, 3.0, 0.0, -1.2)
    ages = np.linspace(0.25, 0.5, 6)
    scaled = [InterceptionController()(6.0, 3.0, 0.0, -1.2, track_age=a) for a in ages]
    factors = [c.v / fresh.v for c in scaled]
    assert factors == pytest.approx(np.clip(2 - 2 * ages / 0.5, 0, 1), abs=1e-12)
    for c, f in zip(scaled[:-1], factors):
        assert c.omega == pytest.approx(f * fresh.omega, abs=1e-12)


def test_a_dropout_does_not_drive_the_robot_blind_into_the_person():
    """The book's occlusion (person hidden 1-5 s), seed 1: before, the robot
    passed 0.14 m from the person at 1 m/s on a phantom track."""
    scenario = occluded(scenarios.get("straight").replace(seed=1), (1.0, 5.0))
    episode = simulation.simulate(scenario, sensing=scenario.sensing())
    m = episode.metrics
    assert_safe(m)
    assert m["phantom_s"] == 0
    assert episode.metrics["min_distance_m"] >= 1.0 - SAFE
    hidden = (episode.t >= 1.0 + 0.5) & (episode.t < 5.0)
    assert np.all(episode.command[hidden, 0] == 0)  # standing while the person is not seen


def test_bad_track_inputs_are_refused():
    controller = InterceptionController()
    with pytest.raises(ValueError, match="track_age"):
        controller(6.0, 3.0, 0.0, -1.2, track_age=-1.0)
    with pytest.raises(ValueError, match="sigma_pos"):
        controller(6.0, 3.0, 0.0, -1.2, sigma_pos=math.nan)
    for name, value in (("max_track_age", 0.0), ("max_sigma_pos", -1.0), ("view_limit", 4.0)):
        with pytest.raises(ValueError, match=name):
            ControllerConfig(**{name: value})


# ---------------------------------------------------------------- 2. phantom tracks
def test_one_detection_makes_a_tentative_track_that_drives_nothing_and_dies():
    ekf = TargetEKF(FilterConfig(measurement="cartesian"))
    assert ekf.update([5.0, 1.0]).status == "initialised"
    assert ekf.has_track and not ekf.confirmed
    assert InterceptionController()(*ekf.estimate(), **ekf.track()).v == 0
    for _ in range(30):  # 0.6 s without a second detection
        ekf.predict(0.0, 0.0, 0.02)
    assert ekf.lost and not ekf.has_track


def test_three_detections_confirm_a_track():
    ekf = TargetEKF(FilterConfig(measurement="cartesian"))
    statuses = []
    for k in range(3):
        assert not ekf.confirmed
        statuses.append(ekf.update([5.0, 1.0 + 0.01 * k]).status)
        ekf.predict(0.0, 0.0, 1 / 15)
    assert statuses == ["initialised", "accepted", "accepted"] and ekf.confirmed


def test_occluded_straight_walker_has_no_phantom_over_twenty_seeds(engine):
    base = occluded(scenarios.get(scenarios.DEFAULT), (1.0, 5.0))  # simulate --occlude 1,5
    results = batch.run([(base.replace(seed=s), None, False) for s in range(20)], engine)
    for r in results:
        assert_safe(r)
        assert r["phantom_s"] == 0, r


# ---------------------------------------------------------------- 3. false detections after a gap
def false_detection_admissions(gap, clutter_density, p_outlier=0.1, trials=400):
    """The fraction of false detections (uniform over the image and the range)
    accepted by a track that coasted ``gap`` s, and how many tracks they confirmed."""
    camera = CameraConfig(p_outlier=p_outlier)
    f = EstimationConfig(camera=camera).filter_config().replace(clutter_density=clutter_density)
    rng = np.random.default_rng(0)
    admitted = confirmed = 0
    for _ in range(trials):
        ekf = TargetEKF(f)
        for k in range(15):  # a confirmed track of a walker 6 m ahead
            ekf.update([math.hypot(6.0, 2.0 - 1.2 * k / 15), math.atan2(2.0 - 1.2 * k / 15, 6.0)])
            ekf.predict(0.0, 0.0, 1 / 15)
        for _ in range(int(round(gap * 15))):
            ekf.predict(0.0, 0.0, 1 / 15)
        bearing = math.atan2(ekf.x[3], ekf.x[2])
        z = (rng.uniform(camera.min_range, camera.max_range), bearing + rng.uniform(-0.5, 0.5) * camera.fov)
        if ekf.update(z).status == "accepted":
            admitted += 1
            confirmed += ekf.confirmed
    return admitted / trials, confirmed


@pytest.mark.parametrize("gap", [1.0, 2.0, 2.8])
def test_a_false_detection_after_a_gap_leaves_no_confirmed_track(gap):
    rate, confirmed = false_detection_admissions(gap, EstimationConfig().filter_config().clutter_density)
    assert confirmed == 0
    assert rate < 0.9


def test_the_clutter_test_admits_fewer_false_detections_after_long_gaps():
    """With 10 % false detections the clutter test (person more likely than clutter)
    binds once S has grown: after 2.8 s it admits fewer than the 99 % gate alone."""
    density = EstimationConfig(camera=CameraConfig(p_outlier=0.1)).filter_config().clutter_density
    with_test, _ = false_detection_admissions(2.8, density)
    gate_only, _ = false_detection_admissions(2.8, 0.0)
    assert with_test < gate_only


def test_repeated_rejections_reinitialise_fast():
    """Cartesian detections with sigma = 0.02 m of a person who turns 90 deg: the
    walking prediction rejects them; after max_rejections (before: 10) the next
    one starts a new track, confirmed three frames later with the new velocity."""
    ekf = TargetEKF(FilterConfig(measurement="cartesian"))
    T, p, v = 1 / 15, np.array([6.0, 2.0]), np.array([-1.2, 0.0])
    statuses = []
    for k in range(60):
        if k == 30:
            v = np.array([0.0, -1.2])
        p = p + v * T
        statuses.append(ekf.update(p, 0.0004 * np.eye(2)).status)
        ekf.predict(0.0, 0.0, T)
    first = statuses.index("reinitialised")
    assert statuses[30:first] == ["rejected"] * ekf.config.max_rejections
    assert statuses[first + 1:] == ["accepted"] * (59 - first)
    assert ekf.confirmed and np.allclose(ekf.x[:2], v, atol=0.05) and np.allclose(ekf.x[2:], p + v * T, atol=0.05)


# ---------------------------------------------------------------- 4. the camera
def test_the_pan_does_not_swing_the_long_way_across_180_degrees():
    limit, fov = math.radians(170), math.radians(60)
    assert pan_target(math.radians(179), limit, limit, fov) == limit
    assert pan_target(math.radians(-179), limit, limit, fov) == limit  # across 180: stays
    assert pan_target(math.radians(-179), -limit, limit, fov) == -limit
    assert pan_target(math.radians(-120), limit, limit, fov) == pytest.approx(math.radians(-120))
    # far beyond a narrow pan range: the nearer limit
    assert pan_target(-3.0, math.radians(90), math.radians(90), fov) == -math.radians(90)


def test_a_person_standing_behind_a_still_robot_stays_in_view():
    """Before: the estimated bearing flipped across +-180 deg and the pan swung
    340 deg through 0; the person was out of view in 81 % of frames."""
    sensing = CameraEKF(seed=2)
    for k in range(500):
        sensing.estimate(k * 0.02, (0.0, 0.0, 0.0), (-5.0, 0.05), (0.0, 0.0), (0.0, 0.0), 0.02)
    counts = sensing.camera.counts
    assert counts["out_of_view"] / counts["frames"] < 0.02
    assert sensing.ekf.confirmed


def test_the_scan_starts_towards_where_the_person_went():
    camera = Camera(CameraConfig())
    camera.pan = 0.5
    camera.point(0.4, 0.02)  # the person is to the right of the pan
    camera.scan(0.02)
    assert camera.pan < 0.5
    camera.point(1.5, 0.02)  # now to the left
    before = camera.pan
    camera.scan(0.02)
    assert camera.pan > before


def walk_behind_an_occlusion(t0, t1, seed, omega=0.0, steps=250, T=0.02):
    """A walker crossing 5 m ahead of a robot that turns at ``omega`` (or stands),
    hidden from t0 to t1; per step: t, pan, whether the track is fresh, whether
    it is stale, its last confirmed bearing, and the bearing (computed here, in
    F_W) of the estimate at the last detection a confirmed track took."""
    camera = CameraConfig(occlusions=((t0, t1),), p_outlier=0.0, p_miss=0.0)
    sensing = CameraEKF(EstimationConfig(camera=camera), seed=seed)
    pose, held, rows = np.zeros(3), None, []
    for k in range(steps):
        t = k * T
        sensing.estimate(t, tuple(pose), (5.0, 2.0 - 1.2 * t), (0.0, -1.2), (0.0, omega), T)
        ekf = sensing.ekf
        if ekf.confirmed and ekf.since_accepted == 0.0:  # a detection of a confirmed track: the world point
            c, s_ = math.cos(pose[2]), math.sin(pose[2])
            x1, x2 = ekf.x[2:]
            held = (pose[0] + c * x1 - s_ * x2, pose[1] + s_ * x1 + c * x2)
        want = math.atan2(held[1] - pose[1], held[0] - pose[0]) - pose[2]
        assert sensing.track()["reacquire_bearing"] == (ekf.reacquire_bearing)
        rows.append((t, sensing.camera.pan, ekf.fresh, ekf.has_track and not ekf.fresh, ekf.confirmed_bearing,
                     math.atan2(math.sin(want), math.cos(want)), ekf.reacquire_bearing))
        pose = pose + np.array([0.0, 0.0, omega * T])
    return rows


@settings(max_examples=10, deadline=None)
@given(t0=st.floats(0.3, 2.0), length=st.floats(1.0, 2.4), seed=st.integers(0, 1000),
       omega=st.sampled_from([0.0, 0.5, -0.5]))
def test_a_stale_track_holds_the_pan_at_the_last_confirmed_bearing(t0, length, seed, omega):
    """Before: once the detections stopped, the pan followed the coasting
    prediction (a walker still walking, or a person who stopped and was lost);
    now it holds the bearing of the last detection a confirmed track took, kept
    in F_R as the robot turns."""
    rows = walk_behind_an_occlusion(t0, t0 + length, seed, omega)
    stale = [r for r in rows if r[3]]
    assert len(stale) > 10  # the track went stale (0.5 s after the last detection) before it was seen again
    for t, pan, fresh, _, confirmed_bearing, want, aim in stale:
        assert confirmed_bearing == pytest.approx(want, abs=1e-6)
        assert aim == confirmed_bearing  # the re-acquire turn aims there too
    # within a pan step of being stale, the pan is at that bearing, not the prediction's
    settled = stale[int(math.ceil(0.2 / 0.02)):]
    assert settled and all(abs(pan - b) < 1e-9 for _, pan, _, _, b, _, _ in settled)
    # while the track is fresh, the turn aims at its estimate
    for t, pan, fresh, _, _, _, aim in rows:
        if fresh:
            assert abs(aim) <= math.pi


def test_the_last_confirmed_position_moves_with_the_robot_only():
    """A stale track's last confirmed position is a point at rest in F_W seen
    from the moving robot: the same as the exact unicycle step (eq. 9) and eq.
    (3) give, however the person's estimate coasts."""
    from interception import generated as G

    ekf = coasted(0.0)
    start = ekf.confirmed_position
    pose = (0.0, 0.0, 0.0)
    for k in range(100):
        v, omega = 0.8, 1.2 * math.sin(0.1 * k)
        ekf.predict(v, omega, 0.02)
        pose = tuple(float(o) for o in G.unicycle_step(*pose, v, omega, 0.02))
    want = G.relative_state(*pose, *start, 0.0, 0.0)[:2]
    assert ekf.confirmed_position == pytest.approx([float(w) for w in want], abs=1e-9)
    assert ekf.confirmed_bearing == pytest.approx(math.atan2(*reversed(ekf.confirmed_position)), abs=1e-12)
    assert not ekf.fresh and ekf.has_track


def test_the_reacquire_turn_aims_at_the_last_confirmed_bearing():
    """Before: the stale track's coasting estimate set the turn (here to the left,
    towards +0.46 rad); now ``reacquire_bearing`` does (to the right): the
    estimate's while the track is fresh, else the last confirmed one."""
    ekf = coasted(1.0)  # stale: the estimate coasted 1.2 m since the last detection
    assert not ekf.fresh
    assert ekf.reacquire_bearing == ekf.confirmed_bearing
    coasting = math.atan2(ekf.x[3], ekf.x[2])
    assert abs(ekf.reacquire_bearing - coasting) > 0.05
    fresh = coasted(0.2)
    assert fresh.fresh and fresh.reacquire_bearing == pytest.approx(math.atan2(fresh.x[3], fresh.x[2]), abs=1e-12)
    c = ControllerConfig()
    cmd = InterceptionController(c)(6.0, 3.0, 0.0, -1.2, track_age=0.8, reacquire_bearing=-0.4)
    assert cmd.mode == "reacquire" and cmd.v == 0.0
    assert cmd.omega == pytest.approx(c.k1 * -0.4, abs=1e-12)
    far = InterceptionController(c)(6.0, 3.0, 0.0, -1.2, track_age=0.8, reacquire_bearing=3.0)
    assert far.omega == pytest.approx(c.omega_max, abs=1e-12)  # the turn saturates
    # without a confirmed bearing (none yet), towards the estimate's
    assert InterceptionController(c)(6.0, 3.0, 0.0, -1.2, track_age=0.8).omega > 0
    # a fresh track is not affected
    fresh = InterceptionController(c)(6.0, 3.0, 0.0, -1.2)
    assert InterceptionController(c)(6.0, 3.0, 0.0, -1.2, reacquire_bearing=-0.4) == fresh
    with pytest.raises(ValueError, match="reacquire_bearing"):
        InterceptionController(c)(6.0, 3.0, 0.0, -1.2, reacquire_bearing=math.nan)


def test_occlusion_windows_hide_everything_and_are_checked():
    camera = Camera(CameraConfig(occlusions=((0.5, 1.0),), p_outlier=1.0), seed=0)
    camera.acquire(0.0, (0.0, 0.0, 0.0), (5.0, 0.0), (0.0, 0.0))
    seen = [bool(camera.capture(k * 0.02, (0.0, 0.0, 0.0), (5.0, 0.0), (0.0, 0.0))) for k in range(1, 75)]
    t = np.arange(1, 75) * 0.02
    assert not any(s for s, tk in zip(seen, t) if 0.5 <= tk < 1.0)
    assert any(s for s, tk in zip(seen, t) if tk >= 1.0)
    for bad in (((1.0, 0.5),), ((-1.0, 2.0),), ((1.0,),), 3.0):
        with pytest.raises(ValueError, match="occlusion"):
            CameraConfig(occlusions=bad)


def test_the_view_limit_is_the_cameras():
    """Pan limit + half the field of view, less one frame period's turn at omega_max:
    a still person at the limit is in the next frame; pi for a camera that sees all round."""
    from interception.simulation import camera

    fixed = CameraConfig(pan_limit=0.0)
    assert camera.view_limit(fixed, 1.5) == pytest.approx(math.radians(30.0) - 1.5 / 15.0, abs=1e-15)
    assert camera.view_limit(CameraConfig(), 1.5) == math.pi  # 170 + 30 deg: all round
    scenario = scenarios.get("straight")
    e = scenario.estimation
    scenario = scenario.replace(robot_start=(0.0, 0.0, 0.7), estimation=e.replace(camera=fixed), duration=1.0)
    episode = simulation.simulate(scenario, sensing=scenario.sensing())
    assert episode.config.view_limit == camera.view_limit(fixed, 1.5)  # the closed loop's controller knows it
    assert simulation.simulate(scenario).config.view_limit == math.pi  # perfect sensing has no camera


def test_unseen_after_is_the_cameras_interval_between_detections():
    """The closed loop narrows ``unseen_after`` to one frame period and the latency of its
    camera (a 30 Hz camera: 1/30 s), in the readable loop and the batch engine alike; a
    track is never older than that between two frames that are not missed."""
    from interception.simulation import camera
    from interception.batch import batch

    base = scenarios.get("straight")
    e = base.estimation
    for cam, want in ((e.camera, 1.0 / 15.0), (e.camera.replace(rate=30.0), 1.0 / 30.0),
                      (e.camera.replace(rate=5.0), 0.1), (e.camera.replace(rate=30.0, latency=0.04), 1 / 30 + 0.04)):
        assert camera.detection_interval(cam) == pytest.approx(1.0 / cam.rate + cam.latency, abs=1e-15)
        scenario = base.replace(estimation=e.replace(camera=cam.replace(p_miss=0.0, p_outlier=0.0)), duration=2.0)
        episode = simulation.simulate(scenario, sensing=scenario.sensing())
        assert episode.config.unseen_after == pytest.approx(want, abs=1e-15)
        task = batch._task((scenario, None, False))
        assert batch.parameters(task)[batch.PARAMETERS.slice("unseen_after")][0] == pytest.approx(want, abs=1e-15)
        # no frame missed: once the track is confirmed, its age stays within the interval
        confirmed = episode.track[:, 1] > 0.5
        assert confirmed.any() and episode.track[confirmed, 0].max() <= camera.detection_interval(cam) + 1e-9
    assert simulation.simulate(base, duration=0.1).config.unseen_after == 0.1  # perfect sensing has no camera


def test_a_fixed_camera_turns_the_robot_to_keep_the_person_in_view(engine):
    """With a fixed camera (60 deg image) the controller, which knows the camera,
    stands and turns where the person would leave the image: safe, and the
    person is in view (a confirmed track) much longer than with a controller
    that does not know the camera (view_limit pi: it drives the person out of
    the image, then stands on the stale track)."""
    base = scenarios.get("straight")
    e = base.estimation
    fixed = base.replace(robot_start=(0.0, 0.0, 0.7), estimation=e.replace(camera=e.camera.replace(pan_limit=0.0)))
    knowing = batch.run([(fixed.replace(seed=s), None, False) for s in range(5)], engine)
    for r in knowing:
        assert_safe(r)
    unknowing = []
    for seed in range(5):
        s = fixed.replace(seed=seed)
        unknowing.append(simulation.simulate(s, sensing=s.sensing(), controller=InterceptionController(s.controller))
                         .metrics)
    lost = [metrics.tracking_totals(r)["track_lost_s"] for r in (knowing, unknowing)]
    assert lost[0] < lost[1] / 3


# ---------------------------------------------------------------- 5. a person who stops
def test_beta_one_ends_facing_the_person_whenever_it_counts(engine):
    """Before: 9 of 10 runs counted as intercepted, 6 of them 64-153 deg from facing."""
    base = scenarios.get(scenarios.DEFAULT)  # simulate --beta 1.0 --seed s
    results = batch.run([(base.replace(seed=s), base.controller.replace(beta=1.0), False) for s in range(10)],
                        engine)
    for r in results:
        if r["intercepted"]:
            assert abs(r["heading_error_deg"]) <= r["angle_tolerance_deg"], r
        assert_safe(r)
    assert sum(r["intercepted"] for r in results) >= 9


def test_intercepted_needs_facing_the_person():
    config = ControllerConfig()
    arrival = (5.0, np.array([0.0, 0.0]), np.array([1.2, 0.0]), np.array([-1.0, 0.0]))
    facing = metrics.outcome("x", config, arrival, math.radians(3.0), 1.1, 5.0, 8.0)
    away = metrics.outcome("x", config, arrival, math.radians(60.0), 1.1, 5.0, 8.0)
    assert facing["intercepted"] and facing["facing"]
    assert not away["intercepted"] and not away["facing"]


# ---------------------------------------------------------------- 6. no state before the first detection
def test_a_fresh_filter_has_no_track():
    ekf = interception.TargetEKF()
    assert ekf.estimate() is None
    assert not ekf.lost and not ekf.has_track and not ekf.confirmed
    assert ekf.track() == {"track_age": NO_TRACK, "track_confirmed": 0.0, "sigma_pos": NO_TRACK, "sigma_r": NO_TRACK,
                           "sigma_c": NO_TRACK, "reacquire_bearing": NO_TRACK}
    assert InterceptionController()(6.0, 3.0, 0.0, -1.2, **ekf.track()).v == 0
    assert interception.FilterConfig is FilterConfig


# ---------------------------------------------------------------- the targets, in general
def stop_abruptly(scenario, pause):
    w = scenario.walker
    return scenario.replace(walker=StopAndGoWalker(start=tuple(w.start), heading=w.heading, speed=w.speed,
                                                   walk=2.0, pause=pause, ramp=0.05))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 10_000), start=st.floats(0.0, 12.0), length=st.floats(0.5, 5.0),
       p_outlier=st.floats(0.0, 0.1), stops=st.booleans(), pause=st.floats(0.5, 3.0))
def test_safety_over_dropouts_clutter_and_persons_who_stop(engine, seed, start, length, p_outlier, stops, pause):
    base = scenarios.get("straight").replace(seed=seed)
    if stops:
        base = stop_abruptly(base, pause)
    e = base.estimation
    scenario = base.replace(estimation=e.replace(camera=e.camera.replace(p_outlier=p_outlier,
                                                                         occlusions=((start, start + length),))))
    [r] = batch.run([(scenario, None, False)], engine)
    assert_safe(r)


def test_the_batch_engine_equals_the_python_path_with_dropouts_and_clutter(engine):
    """Occlusion windows, clutter and a person who stops: every row (the track
    included) and every metric as in simulation.simulate."""
    base = scenarios.get("straight")
    e = base.estimation
    cases = [occluded(base.replace(seed=1), (1.0, 5.0)),
             occluded(stop_abruptly(base.replace(seed=3), 2.0), (0.5, 1.5), (6.0, 7.0)),
             base.replace(seed=4, estimation=e.replace(camera=e.camera.replace(p_outlier=0.1)))]
    episodes = batch.run_batch([(s, None, False) for s in cases], engine, rows=True)
    results = batch.run([(s, None, False) for s in cases], engine)
    for scenario, got, result in zip(cases, episodes, results):
        want = simulation.simulate(scenario, sensing=scenario.sensing())
        for name in ("estimate", "command", "distance", "track"):
            assert np.max(np.abs(getattr(got, name) - getattr(want, name))) <= 1e-9, name
        assert (got.mode == want.mode).all()
        for key in metrics.TRACKING_KEYS + ("intercepted", "facing", "heading_error_deg"):
            assert result[key] == pytest.approx(want.metrics[key], abs=1e-9), key


@pytest.mark.parametrize("name", ["eth_hotel", "ucy_zara01"])
def test_every_recorded_person_is_approached_safely(name, engine):
    """Every person of both recorded scenes (the recorded-person start): the robot's
    own motion never brings it within d_stop - 0.05 m, it never drives on a stale
    or unconfirmed track, and no confirmed track is a phantom."""
    from interception.people import pedestrians

    path = pedestrians.recording(name)
    tasks = [(scenarios.recorded(path, p, seed=p, min_duration=12.0), None, False)
             for p in pedestrians.people(path, 12.0)]
    results = batch.run(tasks, engine)
    for r in results:
        assert_safe(r)
    assert metrics.tracking_totals(results)["phantom_s"] == 0


@given(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(1e-6, 1.0))
def test_sigma_pos_is_the_square_root_of_the_largest_eigenvalue(a, b, c, floor):
    from interception import generated as G

    L = np.array([[a, 0.0], [b, c]])
    P = L @ L.T + floor * np.eye(2)
    want = math.sqrt(np.linalg.eigvalsh(P)[-1])
    assert float(G.position_deviation(P[0, 0], P[0, 1], P[1, 1])) == pytest.approx(want, rel=1e-9)


# ---------------------------------------------------------------- a person who walks while unseen
#: (seed, occlusion start, length, p_outlier, pause): a person who stops and walks on
#: towards the robot while the camera sees nothing. On a track the robot coasted on
#: for up to max_track_age, it drove on towards a person it could not see and came
#: within 0.77, 0.91, 0.49 and 0.83 m of them while still closing.
UNSEEN_WALKERS = [(5972, 6.62, 1.28, 0.039, 1.23), (2390, 7.37, 1.96, 0.072, 1.71),
                  (4804, 6.93, 3.29, 0.087, 1.35), (3868, 7.11, 4.25, 0.095, 1.5)]


@pytest.mark.parametrize("case", UNSEEN_WALKERS, ids=lambda c: f"seed{c[0]}")
def test_the_robot_never_closes_on_a_person_who_walked_while_unseen(case, engine):
    seed, start, length, p_outlier, pause = case
    base = stop_abruptly(scenarios.get("straight").replace(seed=seed), pause)
    e = base.estimation
    scenario = base.replace(estimation=e.replace(camera=e.camera.replace(p_outlier=p_outlier,
                                                                         occlusions=((start, start + length),))))
    [r] = batch.run([(scenario, None, False)], engine)
    assert_safe(r)


def test_the_brake_acts_on_the_clearance_an_unseen_person_may_have_left():
    """d - d_stop less v_person_max (track_age - unseen_after): a person estimated
    1.5 m away and standing, last seen 0.3 s ago, may be 1.5 - 2.0 x 0.2 = 1.1 m
    away, so the robot closes no faster than brake x 0.1 m, where eq. (14) asks for
    k1 x 0.4 m on a fresh track; last seen 0.4 s ago the
    clearance is used up and the approach stands still, v and omega exactly 0."""
    config = ControllerConfig()
    fresh = InterceptionController(config)(1.5, 0.0, 0.0, 0.0, track_age=0.0)
    old = InterceptionController(config)(1.5, 0.0, 0.0, 0.0, track_age=0.3)
    older = InterceptionController(config)(1.5, 0.0, 0.0, 0.0, track_age=0.4)
    assert fresh.v == pytest.approx(config.k1 * (1.5 - config.d_stop - config.stop_margin))  # eq. (14), unlimited
    assert 0 < old.v <= config.brake * (0.5 - config.v_person_max * (0.3 - config.unseen_after)) + 1e-12 < fresh.v
    assert (older.v, older.omega) == (0.0, 0.0) and older.mode == "approach"
