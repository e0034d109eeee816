"""Recorded pedestrians: the obsmat loader, the spline and its derivative, the
robot start rule, clear errors, the command line, and the success rate on the
two recorded scenes (a regression guard)."""

import json
import os
import pathlib

import numpy as np
import pytest

from interception import experiments, pedestrians, scenarios, simulation
from interception.cli import main

#: The data sets live in shared/ beside the repository (../shared from its root).
DATA = pathlib.Path(__file__).resolve().parents[2] / "shared" / "data" / "pedestrians"
FILES = ("eth_hotel.obsmat.txt", "ucy_zara01.obsmat.txt")


def data_file(name):
    path = DATA / name
    if not path.exists():
        if os.environ.get("CI"):
            pytest.fail(f"the recorded pedestrians are missing under CI: {path}")
        pytest.skip(f"recorded pedestrians not found at {path} (shared/ beside the repository)")
    return path


def obsmat(rows):
    """Rows (frame, id, x, y) as obsmat text, with a non-zero z that must be ignored."""
    return "\n".join(f"{f:.7e} {p:.7e} {x:.7e} 9.0 {y:.7e} 0.5 0.0 0.1" for f, p, x, y in rows) + "\n"


def straight_rows(person, x0, y0, vx, vy, samples, frame0=1):
    return [(frame0 + 10 * k, person, x0 + vx * 0.4 * k, y0 + vy * 0.4 * k) for k in range(samples)]


@pytest.fixture
def scene(tmp_path):
    """Three people: 1 walks 12 s along +x, 2 walks 10 s along -y, 3 is seen for 2 s;
    their rows interleaved out of order, as in the real files."""
    rows = straight_rows(1, 0.0, 0.0, 1.2, 0.0, 31) + straight_rows(2, 5.0, 9.0, 0.0, -1.3, 26, 41)
    rows += straight_rows(3, 2.0, 2.0, 1.0, 1.0, 6)
    rows = sorted(rows, key=lambda r: (r[0], -r[1]))[::-1]
    path = tmp_path / "scene.obsmat.txt"
    path.write_text(obsmat(rows))
    return path


def test_tracks_are_grouped_sorted_and_timed(scene):
    tracks = pedestrians.load(scene)
    assert list(tracks) == [1, 2, 3]
    t = tracks[2]
    np.testing.assert_allclose(np.diff(t.t), 0.4)
    assert t.t[0] == 0.0 and t.duration == pytest.approx(10.0)
    np.testing.assert_allclose(t.xy[:, 0], 5.0)  # pos_x and pos_y, not the z column
    np.testing.assert_allclose(t.xy[:, 1], 9.0 - 1.3 * t.t, atol=1e-6)
    assert pedestrians.people(scene, 12.0) == [1] and pedestrians.people(scene) == [1, 2]


def test_spline_passes_through_the_samples_with_its_derivative_as_velocity(scene):
    tr = pedestrians.track(scene, 1)
    w = tr.walker()
    p, v = w.states(tr.t)
    np.testing.assert_allclose(p, tr.xy, atol=1e-6)
    np.testing.assert_allclose(v, np.tile([1.2, 0.0], (tr.t.size, 1)), atol=1e-5)  # a straight walk
    # At the 50 Hz simulation rate the path is smooth: no jumps between steps.
    grid = np.arange(0, tr.duration, 0.02)
    assert np.max(np.hypot(*np.diff(w.states(grid)[0], axis=0).T)) < 1.2 * 0.02 * 1.01


def test_the_recorded_spline_velocity_is_its_derivative_on_real_data():
    """On the shipped Zara01 track: the velocity integrates to the change of position."""
    from scipy.integrate import quad

    w = scenarios.get("recorded").walker
    for a, b in [(0.0, 3.3), (2.1, 14.4)]:
        knots = w.t[(w.t > a) & (w.t < b)]
        for i in range(2):
            integral = quad(lambda t: w.state(t)[1][i], a, b, points=knots, limit=400, epsabs=1e-12)[0]
            assert integral == pytest.approx(w.state(b)[0][i] - w.state(a)[0][i], abs=1e-9)


def test_robot_start_is_ahead_and_to_the_left_facing_across_the_path(scene):
    w = pedestrians.track(scene, 1).walker()  # walks along +x from the origin
    x, y, theta = pedestrians.robot_start(w)
    assert (x, y) == pytest.approx((pedestrians.AHEAD, pedestrians.SIDE), abs=1e-6)
    assert theta == pytest.approx(-np.pi / 2, abs=1e-6)  # facing the path, across it
    # The robot has to turn by about 90 degrees to face the person head-on.
    s = scenarios.recorded(scene, 1)
    ep = simulation.simulate(s)
    assert ep.metrics["intercepted"] and np.ptp(ep.pose[:, 2]) > np.deg2rad(60)


@pytest.mark.parametrize("content, message", [
    ("1 2 3\n", "line 1 must have 8 finite numbers"),
    ("1 1 0 0 0 0 0 0\n1 1 nan 0 0 0 0 0\n", "line 2 must have 8 finite numbers"),
    ("1 1 0 0 0 0 0 0\nframe person x z y vx vz vy\n", "line 2"),
    ("", "no rows"),
    ("1 1 0 0 0 0 0 0\n1 1 1 0 0 0 0 0\n", "person 1 appears twice in frame 1"),
])
def test_invalid_files_give_clear_errors(tmp_path, content, message):
    path = tmp_path / "bad.txt"
    path.write_text(content)
    with pytest.raises(ValueError, match=message) as info:
        pedestrians.load(path)
    assert "bad.txt" in str(info.value)


def test_missing_file_unknown_person_and_short_track(tmp_path, scene):
    with pytest.raises(ValueError, match="cannot be read"):
        pedestrians.load(tmp_path / "nowhere.txt")
    with pytest.raises(ValueError, match=r"no person 7; its 3 ids run from 1 to 3"):
        pedestrians.track(scene, 7)
    with pytest.raises(ValueError, match=r"person 3: the track lasts 2.0 s .* at least 8 s"):
        pedestrians.track(scene, 3)
    with pytest.raises(ValueError, match="robot_start must be three numbers"):
        scenarios.recorded(scene, 1, robot_start=(1.0, 2.0))


def test_simulate_a_recorded_person_from_the_command_line(scene, capsys):
    assert main(["simulate", "--track", str(scene), "--person", "1", "--json", "--perfect-sensing"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["scenario"] == "scene.obsmat.txt#1" and r["intercepted"]
    assert main(["simulate", "--track", str(scene), "--person", "1", "--robot-start", "6,-3,1.5708",
                 "--json", "--perfect-sensing"]) == 0
    assert json.loads(capsys.readouterr().out)["intercepted"]


@pytest.mark.parametrize("argv, message", [
    (["--person", "9"], "no person 9"),
    (["--person", "3"], "the track lasts 2.0 s"),
    ([], "--track needs --person"),
    (["--person", "1", "--robot-start", "1,2"], "three finite numbers"),
])
def test_command_line_errors_are_one_line(scene, capsys, argv, message):
    assert run(["simulate", "--track", str(scene), *argv]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def run(argv):
    """The exit status of the command line (argparse's errors exit, the others return)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_pedestrians_command_reports_the_issue_shape(scene, capsys):
    assert main(["pedestrians", str(scene), "--min-duration", "8", "--json", "--processes", "1"]) == 0
    captured = capsys.readouterr()
    r = json.loads(captured.out)
    for key in ("file", "episodes", "success_rate", "min_distance_m", "arrival_time_s",
                "approach_angle_error_deg", "failures"):
        assert key in r
    assert r["episodes"] == 2 and 0.0 <= r["success_rate"] <= 1.0
    assert r["min_distance_m"] == min(p["min_distance_m"] for p in r["people"])
    assert all(set(f) == {"person", "reason"} for f in r["failures"])
    assert "2/2" not in captured.err  # the progress bar is shown on a terminal only
    assert run(["pedestrians", str(scene), "--min-duration", "5"]) == 2
    assert ">= 8" in capsys.readouterr().err


# ---------------------------------------------------------------- the recorded scenes
#: Success rates measured on the two scenes (people with tracks of 12 s or more,
#: camera + EKF, seed = person id, the recorded-person start rule), and the
#: margin the regression guard allows: about one person of the smaller scene
#: (1/24 = 0.042), rounded up to 0.05. Measured with the controller's
#: speed limit near the person and its stop margin: ETH Hotel 21 of 24 (0.875),
#: UCY Zara01 59 of 81 (0.728).
MEASURED = {"eth_hotel.obsmat.txt": 21 / 24, "ucy_zara01.obsmat.txt": 59 / 81}
MARGIN = 0.05


@pytest.fixture(scope="module", params=FILES)
def sweep(request):
    return experiments.pedestrian_sweep(data_file(request.param), 12.0, progress=False)


def test_success_rate_on_the_recorded_scenes(sweep):
    name = pathlib.Path(sweep["file"]).name
    rate = sweep["success_rate"]
    reasons = {f["reason"] for f in sweep["failures"]}
    print(f"{name}: success {rate:.3f} over {sweep['episodes']} people; failures {sweep['failure_counts']}")
    assert sweep["episodes"] == {"eth_hotel.obsmat.txt": 24, "ucy_zara01.obsmat.txt": 81}[name]
    assert rate >= MEASURED[name] - MARGIN, (rate, sweep["failure_counts"])
    assert reasons <= {"out of reach", "lost track", "timeout", "approach angle"}
    assert sweep["min_distance_m"] >= 1.0 - 0.05
