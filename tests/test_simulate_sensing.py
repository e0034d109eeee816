"""The closed loop with the camera and the EKF: the default pedestrian is
intercepted from the estimate, and the command line reports the estimation."""

import json

import pytest

from interception.simulation import simulation
from interception.simulation import scenarios
from interception.cli import main
from interception.simulation.sensing import CameraEKF

ESTIMATION_KEYS = ("rms_position_error", "rms_velocity_error", "mean_nees", "mean_nis", "nis_outside_gate",
                   "rejected", "rejected_outliers", "detections_used", "detections_missed")


@pytest.mark.parametrize("name", ["straight", "stationary"])
def test_scenarios_are_intercepted_from_the_camera_estimate(name):
    scenario = scenarios.get(name)
    for seed in range(8):
        episode = simulation.simulate(scenario.replace(seed=seed), sensing=CameraEKF())
        m = episode.metrics
        assert m["intercepted"], (seed, m)
        assert m["min_distance_m"] >= m["d_stop_m"] - 0.1, (seed, m)
        assert episode.sensing["rms_position_error"] < 0.3


def report(capsys, *options):
    assert main(["simulate", "--json", *options]) == 0
    return json.loads(capsys.readouterr().out)


def test_simulate_uses_the_camera_and_ekf_by_default(capsys):
    r = report(capsys)
    assert r["sensing"] == "camera-ekf" and r["intercepted"]
    e = r["estimation"]
    for key in ESTIMATION_KEYS:
        assert isinstance(e[key], (int, float)), key
    assert e["detections_used"] > 0 and 0.0 <= e["nis_outside_gate"] <= 1.0


def test_perfect_sensing_keeps_the_truth(capsys):
    r = report(capsys, "--perfect-sensing")
    assert r["sensing"] == "perfect" and "estimation" not in r


def test_seed_makes_the_run_reproducible(capsys):
    a, b, c = report(capsys, "--seed", "4"), report(capsys, "--seed", "4"), report(capsys, "--seed", "5")
    assert a == b
    assert a["estimation"] != c["estimation"]


TRACKING_KEYS = ("min_distance_robot_moving_m", "blind_driving_s", "track_lost_s", "phantom_s")


def test_occlude_reproduces_a_dropout_safely(capsys):
    """simulate --occlude 1,5 (the camera sees nothing from 1 s to 5 s), seed 1:
    before, the robot passed 0.14 m from the person on a phantom track."""
    r = report(capsys, "--occlude", "1,5", "--seed", "1")
    assert r["estimation"]["occluded"] > 50  # 4 s at 15 Hz
    assert r["min_distance_robot_moving_m"] >= r["d_stop_m"] - 0.05
    assert r["blind_driving_s"] == 0 and r["phantom_s"] == 0 and r["track_lost_s"] >= 3.0
    both = report(capsys, "--occlude", "1,2", "--occlude", "3,4", "--seed", "1")
    assert both["controller"] and both["estimation"]["occluded"] > 20
    assert main(["simulate", "--occlude", "1,5", "--seed", "1"]) == 0
    assert "blind driving 0.00 s" in capsys.readouterr().out


@pytest.mark.parametrize("bad", ["5,1", "-1,2", "1", "a,b", "1,2,3", "nan,2"])
def test_occlude_refuses_bad_windows(bad, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["simulate", "--occlude", bad])
    assert exit_.value.code == 2
    assert "--occlude" in capsys.readouterr().err


def test_tracking_metrics_are_in_every_json_output(capsys, tmp_path):
    r = report(capsys)
    assert all(key in r for key in TRACKING_KEYS) and "facing" in r
    assert main(["table", "--json", "--seeds", "2", "--processes", "1"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert all(key in row for row in rows for key in TRACKING_KEYS)
    # a recorded scene of one person walking 14 s along +x (obsmat: frame, id, x, z, y, ...)
    lines = [f"{1 + 10 * k:.7e} {1:.7e} {1.2 * 0.4 * k:.7e} 0.0 {0.0:.7e} 0 0 0" for k in range(36)]
    scene = tmp_path / "scene.obsmat.txt"
    scene.write_text("\n".join(lines) + "\n")
    assert main(["pedestrians", str(scene), "--json", "--processes", "1"]) == 0
    p = json.loads(capsys.readouterr().out)
    assert all(key in p for key in TRACKING_KEYS)
    assert all(key in person for person in p["people"] for key in TRACKING_KEYS)
