"""Recorded pedestrians: the obsmat loader, each file's clock, the shipped
recordings, the spline and its derivative, the robot start rule, clear
errors, the command line, and the success rate on the two recorded scenes (a
regression guard)."""

import fnmatch
import json
import pathlib
import subprocess
import tomllib

import numpy as np
import pytest

from interception.people import pedestrians
from interception.simulation import simulation
from interception.simulation import scenarios
from interception.comparison import experiments
from interception.cli import main

ROOT = pathlib.Path(__file__).resolve().parents[1]
#: The shipped recordings, by name (the regression guard below runs on both).
FILES = tuple(pedestrians.RECORDINGS)


def obsmat(rows):
    """Rows (frame, id, x, y, vx, vy) as obsmat text, with non-zero vertical columns that must be ignored."""
    return "\n".join(f"{f:.7e} {p:.7e} {x:.7e} 9.0 {y:.7e} {vx:.7e} -3.0 {vy:.7e}"
                     for f, p, x, y, vx, vy in rows) + "\n"


def straight_rows(person, x0, y0, vx, vy, samples, frame0=1, frames_per_annotation=10):
    """A person walking at (vx, vy) m/s, annotated every 0.4 s, the counter advancing by ``frames_per_annotation``."""
    return [(frame0 + frames_per_annotation * k, person, x0 + vx * 0.4 * k, y0 + vy * 0.4 * k, vx, vy)
            for k in range(samples)]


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


# ---------------------------------------------------------------- the clock of a file
def walkers_file(tmp_path, frames_per_annotation, name="clock.obsmat.txt", velocity_scale=1.0):
    """Two people annotated every 0.4 s, 1.2 m/s along +x for 12 s and 1.0 m/s along +y for 10 s,
    the frame counter advancing by ``frames_per_annotation``; the velocity columns scaled by ``velocity_scale``."""
    rows = straight_rows(1, 0.0, 0.0, 1.2, 0.0, 31, 1, frames_per_annotation)
    rows += straight_rows(2, 3.0, -4.0, 0.0, 1.0, 26, 7, frames_per_annotation)
    rows = [(f, p, x, y, velocity_scale * vx, velocity_scale * vy) for f, p, x, y, vx, vy in rows]
    path = tmp_path / name
    path.write_text(obsmat(sorted(rows)))
    return path


@pytest.mark.parametrize("frames", [10, 6])
def test_the_frame_period_is_inferred_from_the_file(tmp_path, frames):
    """Read with 0.04 s per frame, a file at 6 frames per 0.4 s lasted 0.6 times as long and
    its people walked 10/6 times as fast, without an error."""
    path = walkers_file(tmp_path, frames)
    clock = pedestrians.clock(path)
    assert clock.frame_period_s == pytest.approx(0.4 / frames, rel=1e-12)
    assert clock.frame_step == frames and clock.velocity_period_s == pytest.approx(0.4 / frames, rel=1e-9)
    assert clock.steps == 30 + 25 and "checked by the velocity columns" in clock.source
    tracks = pedestrians.load(path)
    assert tracks[1].duration == pytest.approx(12.0) and tracks[2].duration == pytest.approx(10.0)
    np.testing.assert_allclose(np.diff(tracks[1].t), 0.4)
    assert tracks[1].walker().speed == pytest.approx(1.2) and tracks[2].walker().speed == pytest.approx(1.0)
    s = scenarios.recorded(path, 1)
    assert s.duration == pytest.approx(12.0) and f"frame period {0.4 / frames:.4g} s" in s.description


def test_an_inconsistent_clock_is_refused_with_both_figures(tmp_path):
    """The counter says 10 frames per 0.4 s, the velocity columns 6 (they are 10/6 too large)."""
    path = walkers_file(tmp_path, 10, "odd.obsmat.txt", velocity_scale=10 / 6)
    message = (r"odd.obsmat.txt: inconsistent clock: the velocity columns give 0.024 s per frame \(median over "
               r"55 steps\), the frame spacing 0.04 s \(10 frames per 0.4 s annotation\): 40 % apart, more than "
               r"10 %; give the frame period \(--frame-period S\)")
    with pytest.raises(ValueError, match=message):
        pedestrians.load(path)
    with pytest.raises(ValueError, match="inconsistent clock"):
        scenarios.recorded(path, 1)
    # Given explicitly, the period is used as it is.
    clock = pedestrians.clock(path, frame_period=0.024)
    assert clock.frame_period_s == 0.024 and clock.source == "given"
    assert pedestrians.load(path, 0.024)[1].duration == pytest.approx(0.6 * 12.0)


def test_within_the_tolerance_the_clock_is_accepted(tmp_path):
    """Velocity columns 8 % off (noise, a smoothing filter): within the 10 % tolerance."""
    clock = pedestrians.clock(walkers_file(tmp_path, 10, velocity_scale=1 / 1.08))
    assert clock.frame_period_s == 0.04 and clock.velocity_period_s == pytest.approx(0.04 * 1.08)


def test_without_velocity_columns_the_frame_spacing_times_the_file(tmp_path):
    path = walkers_file(tmp_path, 6, velocity_scale=0.0)
    clock = pedestrians.clock(path)
    assert clock.frame_period_s == pytest.approx(0.4 / 6) and clock.source == "frame spacing"
    assert clock.velocity_period_s is None and clock.steps == 0


@pytest.mark.parametrize("period", [0, -0.04, float("nan"), "x"])
def test_a_bad_frame_period_is_refused(scene, period):
    with pytest.raises(ValueError, match="frame_period must be a (finite )?number > 0, got "):
        pedestrians.load(scene, period)


def test_the_clock_on_the_command_line(tmp_path, capsys):
    path = walkers_file(tmp_path, 6)
    assert main(["pedestrians", str(path), "--min-duration", "8", "--json", "--processes", "1",
                 "--perfect-sensing"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["frame_period_s"] == pytest.approx(0.4 / 6) and r["episodes"] == 2
    assert [p["duration_s"] for p in r["people"]] <= [12.0 + 1e-9, 10.0 + 1e-9]
    assert main(["simulate", "--track", str(path), "--person", "1", "--json", "--perfect-sensing"]) == 0
    assert json.loads(capsys.readouterr().out)["frame_period_s"] == pytest.approx(0.4 / 6)
    odd = walkers_file(tmp_path, 10, "odd.obsmat.txt", velocity_scale=10 / 6)
    for argv in (["pedestrians", str(odd)], ["simulate", "--track", str(odd), "--person", "1"]):
        assert run(argv) == 2
        err = capsys.readouterr().err
        assert "inconsistent clock" in err and "0.024 s per frame" in err and err.count("\n") == 1
    # The user who knows the counter is right (and the velocity columns wrong) says so.
    assert main(["simulate", "--track", str(odd), "--person", "1", "--frame-period", "0.04", "--json",
                 "--perfect-sensing"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["frame_period_s"] == 0.04 and r["intercepted"]
    for argv, message in [(["simulate", "--frame-period", "0.04"], "--frame-period needs --track FILE"),
                          (["simulate", "--track", str(path), "--person", "1", "--frame-period", "0"],
                           "argument --frame-period: must be a finite number > 0"),
                          (["pedestrians", str(path), "--frame-period", "-1"], "must be a finite number > 0")]:
        assert run(argv) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1


def test_the_clocks_of_the_shipped_recordings():
    """Measured: ETH Hotel 0.04009 s per frame from its velocity columns, UCY Zara01 0.04000; both 10 frames
    per annotation."""
    for name, measured, steps in (("eth_hotel", 0.040086, 4493), ("ucy_zara01", 0.040000, 4614)):
        clock = pedestrians.clock(name)
        assert clock.frame_period_s == 0.04 and clock.frame_step == 10 and clock.steps == steps
        assert clock.velocity_period_s == pytest.approx(measured, abs=1e-6)


# ---------------------------------------------------------------- the shipped recordings
def test_the_recordings_are_shipped_and_named():
    for name, path in pedestrians.RECORDINGS.items():
        assert pedestrians.recording(name) == path and path.is_file() and path.name == f"{name}.obsmat.txt"
        assert pedestrians.load(name) == pedestrians.load(path)
    assert len(pedestrians.load("eth_hotel")) == 390 and len(pedestrians.load("ucy_zara01")) == 148
    with pytest.raises(ValueError, match="recording must be one of eth_hotel, ucy_zara01, got 'zara'"):
        pedestrians.recording("zara")
    # The recorded scenario is a person of the shipped Zara01 file.
    assert pedestrians.RECORDED_TRACK == pedestrians.recording("ucy_zara01")
    assert scenarios.get("recorded").walker.duration == pytest.approx(14.4)


def test_the_recordings_and_their_readme_are_package_data():
    """Every file of the data folder (the recordings, their README, their oracles' record) is matched by
    pyproject's package-data, so a wheel carries it."""
    globs = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["interception"]
    package = ROOT / "interception"
    files = [f.relative_to(package).as_posix() for f in (package / "data").rglob("*") if f.is_file()]
    assert {"data/pedestrians/README.md", "data/oracles.json"} <= set(files) and len(files) == 4
    assert all(any(fnmatch.fnmatch(f, g) for g in globs) for f in files), (files, globs)


def test_the_project_reads_nothing_outside_its_tree():
    """No tracked file refers to a folder beside the repository."""
    try:
        tracked = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        pytest.skip("not a git checkout")
    shared = "sha" + "red"  # spelled apart, so that this file does not match itself
    outside = ("../" + shared, shared + "/data", f'"{shared}" / "data"')
    hits = [(f, o) for f in tracked.split() if (ROOT / f).is_file() and (ROOT / f).stat().st_size < 2_000_000
            for o in outside if o in (ROOT / f).read_text(errors="ignore")]
    assert hits == []


def test_the_shipped_recordings_by_name_on_the_command_line(capsys):
    assert main(["simulate", "--track", "ucy_zara01", "--person", "12", "--json", "--perfect-sensing"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["scenario"] == "ucy_zara01.obsmat.txt#12" and r["frame_period_s"] == 0.04
    assert main(["pedestrians", "eth_hotel", "--min-duration", "30", "--json", "--processes", "1"]) == 0
    r = json.loads(capsys.readouterr().out)
    assert r["file"] == "eth_hotel" and r["episodes"] == 3 and r["frame_period_s"] == 0.04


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
    return experiments.pedestrian_sweep(request.param, 12.0, progress=False)


def test_success_rate_on_the_recorded_scenes(sweep):
    name = pedestrians.recording(sweep["file"]).name
    rate = sweep["success_rate"]
    reasons = {f["reason"] for f in sweep["failures"]}
    print(f"{name}: success {rate:.3f} over {sweep['episodes']} people; failures {sweep['failure_counts']}")
    assert sweep["episodes"] == {"eth_hotel.obsmat.txt": 24, "ucy_zara01.obsmat.txt": 81}[name]
    assert rate >= MEASURED[name] - MARGIN, (rate, sweep["failure_counts"])
    assert reasons <= {"out of reach", "lost track", "timeout", "approach angle", "unreachable"}
    assert sweep["min_distance_m"] >= 1.0 - 0.05
    assert sweep["frame_period_s"] == 0.04 and sweep["clock"]["frame_step"] == 10
