"""The simulated camera: frame rate, field of view, noise, misses, outliers,
latency, pointing, reproducibility; and the camera + EKF sensing glue.

The truth for the checks is computed here independently (numpy hypot and
atan2 in the world frame), not with the generated functions the camera uses.
"""

import json
import math

import numpy as np
import pytest
from scipy.stats import binom, chi2

from interception.simulation.camera import Camera, CameraConfig
from interception.simulation.sensing import CameraEKF, EstimationConfig

POSE = (1.0, -1.0, 0.4)


def world_to_depth_bearing(pose, person):
    dx, dy = person[0] - pose[0], person[1] - pose[1]
    return math.hypot(dx, dy), math.atan2(dy, dx) - pose[2]


def person_at(depth, bearing, pose=POSE):
    a = pose[2] + bearing
    return (pose[0] + depth * math.cos(a), pose[1] + depth * math.sin(a))


def frames(camera, seconds, person, velocity=(0.0, 0.0), T=0.02, pose=POSE):
    """Run the camera at the control rate; all detections delivered, with their delivery times."""
    out = []
    for k in range(int(round(seconds / T))):
        for d in camera.capture(k * T, pose, person, velocity):
            out.append((k * T, d))
    return out


def test_frame_rate_differs_from_the_control_rate():
    camera = Camera(CameraConfig(rate=15.0, p_miss=0.0, p_outlier=0.0), seed=0)
    camera.pan = 0.2
    got = frames(camera, 10.0, person_at(5.0, 0.2))
    assert camera.counts["frames"] == 150
    assert len(got) == 150
    gaps = np.diff([t for t, _ in got])
    assert np.all((gaps > 0.059) & (gaps < 0.081))  # frames on control steps: 3 or 4 steps apart


@pytest.mark.parametrize("depth", [2.0, 6.0, 11.0])
def test_noise_grows_with_range_as_configured(depth):
    c = CameraConfig(p_miss=0.0, p_outlier=0.0, rate=50.0)
    camera = Camera(c, seed=1)
    camera.pan = 0.3
    true_depth, true_bearing = world_to_depth_bearing(POSE, person_at(depth, 0.3))
    got = [d for _, d in frames(camera, 80.0, person_at(depth, 0.3))]
    e_depth = np.array([d.depth for d in got]) - true_depth
    e_bearing = np.array([d.bearing for d in got]) - true_bearing
    n = len(got)
    sigma_d = math.sqrt(c.sigma_depth0 ** 2 + (c.depth_fraction * depth) ** 2)
    for error, sigma in ((e_depth, sigma_d), (e_bearing, c.sigma_bearing)):
        assert abs(error.mean()) < 4 * sigma / math.sqrt(n)  # unbiased
        low, high = chi2.ppf([0.0005, 0.9995], n) / n
        assert low < np.mean(error ** 2) / sigma ** 2 < high  # the configured variance


def test_field_of_view_and_range():
    c = CameraConfig(p_miss=0.0, p_outlier=0.0, fov=math.radians(60))
    for depth, bearing, seen in ((5.0, math.radians(29), True), (5.0, math.radians(31), False),
                                 (14.9, 0.0, True), (15.1, 0.0, False), (0.4, 0.0, False)):
        camera = Camera(c, seed=0)
        got = frames(camera, 1.0, person_at(depth, bearing))
        assert (len(got) == 15) == seen and (len(got) == 0) != seen
        if not seen:
            assert camera.counts["out_of_view"] == 15


def test_misses_and_outliers_happen_at_their_rates():
    c = CameraConfig(p_miss=0.1, p_outlier=0.05)
    camera = Camera(c, seed=2)
    camera.pan = 0.1
    got = [d for _, d in frames(camera, 200.0, person_at(5.0, 0.1))]
    counts, n = camera.counts, camera.counts["frames"]
    assert n == 3000
    for observed, p, trials in ((counts["outliers"], c.p_outlier, n),
                                (counts["missed"], c.p_miss, n - counts["outliers"])):
        assert binom.ppf(0.0005, trials, p) <= observed <= binom.ppf(0.9995, trials, p)
    outliers = [d for d in got if d.outlier]
    assert len(outliers) == counts["outliers"]
    # A false detection lies somewhere in the image and the range, not at the person.
    assert all(c.min_range <= d.depth <= c.max_range and abs(d.bearing - 0.1) <= c.fov / 2 + 1e-12
               for d in outliers)
    assert np.std([d.depth for d in outliers]) > 2.0


def test_latency_delays_delivery():
    c = CameraConfig(p_miss=0.0, p_outlier=0.0, latency=0.1)
    camera = Camera(c, seed=0)
    got = frames(camera, 2.0, person_at(5.0, 0.0))
    assert got and all(abs(delivered - d.t - 0.1) < 0.02 + 1e-9 and delivered >= d.t + 0.1 - 1e-9
                       for delivered, d in got)


def test_same_seed_same_run_different_seed_different_run():
    def detections(seed):
        return [(t, d.depth, d.bearing, d.outlier) for t, d in frames(Camera(seed=seed), 5.0, person_at(5.0, 0.0))]
    assert detections(4) == detections(4)
    assert detections(4) != detections(5)


def test_pointing_is_rate_and_range_limited():
    c = CameraConfig(pan_rate=1.0, pan_limit=math.radians(90))
    camera = Camera(c)
    camera.point(math.radians(120), 0.1)
    assert camera.pan == pytest.approx(0.1)
    for _ in range(100):
        camera.point(math.radians(120), 0.1)
    assert camera.pan == pytest.approx(math.radians(90))
    camera.point(-3.0 + 2 * math.pi, 0.1)  # the same as -3 rad: wrapped, then clipped to -90 deg
    assert camera.pan == pytest.approx(math.radians(90) - 0.1)
    pans = []
    for _ in range(200):
        camera.scan(0.1)
        pans.append(camera.pan)
    assert min(pans) == pytest.approx(-math.radians(90)) and max(pans) == pytest.approx(math.radians(90))


def test_acquisition_needs_the_person_in_range():
    camera = Camera(seed=0)
    d = camera.acquire(0.0, POSE, person_at(7.0, 1.0), (0.0, 0.0))
    assert not d.outlier and abs(d.depth - 7.0) < 1.0 and camera.pan == pytest.approx(1.0)
    with pytest.raises(ValueError, match="person_position"):
        Camera(seed=0).acquire(0.0, POSE, person_at(20.0, 0.0), (0.0, 0.0))


@pytest.mark.parametrize("bad", [dict(rate=0.0), dict(p_miss=1.5), dict(max_range=0.1), dict(latency=-0.1),
                                 dict(fov=-1.0), dict(pan_limit=4.0)])
def test_config_is_checked(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        CameraConfig(**bad)


# ---------------------------------------------------------------- sensing glue
def walk(sensing, seconds=20.0, T=0.02, omega=0.5):
    """A robot turning on the spot-ish while a person crosses in front of it."""
    pose = np.array([0.0, 0.0, 0.0])
    out = []
    command = (0.0, 0.0)
    for k in range(int(seconds / T)):
        t = k * T
        person = np.array([6.0, 3.0]) + np.array([0.0, -0.6]) * t
        out.append(sensing.estimate(t, tuple(pose), tuple(person), (0.0, -0.6), command, T))
        command = (0.2, omega * math.sin(0.3 * t))
        v, w = command
        pose = pose + T * np.array([v * math.cos(pose[2] + w * T / 2), v * math.sin(pose[2] + w * T / 2), w])
    return out


def test_camera_ekf_tracks_and_summarises():
    sensing = CameraEKF(seed=3)
    walk(sensing)
    s = sensing.summary()
    json.dumps(s)
    assert s["rms_position_error"] < 0.3 and s["rms_velocity_error"] < 0.3
    assert s["tracked_fraction"] == 1.0
    # Frames while the pan swings round its +-170 deg limit see nothing; of the others
    # about 5 % are missed and 2 % false.
    assert s["frames"] == 300 and s["detections_used"] >= 0.85 * (s["frames"] - s["out_of_view"])
    h = sensing.history
    assert h["estimate"].shape == h["truth"].shape == h["variance"].shape == (1000, 4)
    assert np.all(h["variance"] > 0)


def test_camera_ekf_is_reproducible_and_reset():
    a, b = CameraEKF(seed=9), CameraEKF(seed=9)
    ea, eb = walk(a, 5.0), walk(b, 5.0)
    assert ea == eb
    a.reset()
    assert walk(a, 5.0) == ea
    a.reset(seed=10)
    assert walk(a, 5.0) != ea


def test_late_detections_are_applied_at_their_frame():
    """With 0.2 s latency every detection is used, at the step of its frame (replayed), and
    the estimate stays accurate and consistent."""
    config = EstimationConfig(camera=EstimationConfig().camera.replace(latency=0.2, p_outlier=0.0))
    sensing = CameraEKF(config, seed=5)
    walk(sensing, omega=1.0)
    s = sensing.summary()
    assert s["late"] == 0 and s["detections_used"] >= 0.85 * (s["frames"] - s["out_of_view"])
    assert s["rms_position_error"] < 0.3
    assert s["mean_nees"] < chi2.ppf(0.99, 4)


def test_cartesian_measurements_from_the_camera():
    config = EstimationConfig(filter=EstimationConfig().filter.replace(measurement="cartesian"))
    sensing = CameraEKF(config, seed=3)
    walk(sensing)
    s = sensing.summary()
    assert s["measurement"] == "cartesian" and s["rms_position_error"] < 0.3


def test_estimate_checks_its_arguments():
    sensing = CameraEKF(seed=0)
    with pytest.raises(ValueError, match="pose"):
        sensing.estimate(0.0, (0.0, 0.0), (5.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.02)
    with pytest.raises(ValueError, match="T"):
        sensing.estimate(0.0, (0.0, 0.0, 0.0), (5.0, 0.0), (0.0, 0.0), (0.0, 0.0), 0.0)
    with pytest.raises(ValueError, match="person_velocity"):
        sensing.estimate(0.0, (0.0, 0.0, 0.0), (5.0, 0.0), (math.nan, 0.0), (0.0, 0.0), 0.02)
