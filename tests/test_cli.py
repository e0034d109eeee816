"""The command line: the default run, the JSON contract, and bad input."""

import argparse
import json
import subprocess
import sys

import pytest

from interception.cli import build_parser, main


def test_simulate_json_contract(capsys):
    assert main(["simulate", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    for key in ("intercepted", "arrival_time_s", "approach_angle_error_deg", "heading_error_deg", "min_distance_m"):
        assert key in report
    assert report["intercepted"] is True
    assert abs(report["approach_angle_error_deg"]) < 10
    assert report["min_distance_m"] >= report["d_stop_m"] - 0.05


def test_simulate_summary_and_plot(tmp_path, capsys):
    png = tmp_path / "episode.png"
    assert main(["simulate", "--target", "stationary", "--plot", str(png)]) == 0
    out = capsys.readouterr().out
    assert "intercepted" in out and str(png) in out
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_options_reach_the_controller(capsys):
    assert main(["simulate", "--json", "--horizon", "40", "--goal", "person", "--k1", "0.7", "--k2", "2",
                 "--v-max", "0.9", "--omega-max", "1.2", "--d-stop", "1.2", "--beta", "0.1"]) == 0
    c = json.loads(capsys.readouterr().out)["controller"]
    assert (c["horizon_mode"], c["horizon"], c["goal"], c["k1"], c["k2"], c["v_max"], c["omega_max"],
            c["d_stop"], c["beta"]) == ("fixed", 40, "person", 0.7, 2.0, 0.9, 1.2, 1.2, 0.1)
    assert main(["simulate", "--json", "--no-prediction"]) == 0
    assert json.loads(capsys.readouterr().out)["controller"]["predict"] is False


@pytest.mark.parametrize("option,value,expected", [
    ("--k1", "nan", "--k1: must be a finite number > 0"),
    ("--k1", "-1", "--k1: must be a finite number > 0"),
    ("--k2", "inf", "--k2: must be a finite number > 0"),
    ("--v-max", "0", "--v-max: must be a finite number > 0"),
    ("--omega-max", "-3", "--omega-max: must be a finite number > 0"),
    ("--d-stop", "0", "--d-stop: must be a finite number > 0"),
    ("--d-stop", "-0.5", "--d-stop: must be a finite number > 0"),
    ("--beta", "4", "--beta: must be a finite number >= -3.14159 and <= 3.14159"),
    ("--beta", "nan", "--beta: must be a finite number"),
    ("--horizon", "-2", "--horizon: must be 'time-to-go', 'continuous' or a whole number"),
    ("--horizon", "soon", "--horizon: must be 'time-to-go', 'continuous' or a whole number"),
    ("--seed", "-1", "--seed: must be a whole number >= 0"),
    ("--duration", "0", "--duration: must be a finite number > 0"),
    ("--speed", "0", "--speed: must be a finite number > 0 and <= 3"),
    ("--speed", "nan", "--speed: must be a finite number > 0 and <= 3"),
    ("--speed", "4", "--speed: must be a finite number > 0 and <= 3"),
    ("--frame-period", "0", "--frame-period: must be a finite number > 0"),
    ("--target", "nobody", "--target: invalid choice: 'nobody'"),
])
def test_bad_values_exit_2_with_one_line(option, value, expected, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(["simulate", option, value])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert expected in err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_console_script_runs_and_check_passes():
    run = subprocess.run([sys.executable, "-m", "interception.cli", "regenerate", "--check"],
                         capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    run = subprocess.run([sys.executable, "-m", "interception.cli", "simulate", "--k1", "nan"],
                         capture_output=True, text=True)
    assert run.returncode == 2 and "Traceback" not in run.stderr


def run(argv):
    """The exit status of the command line (argparse's errors exit, the others return)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def one_line_error(capsys, *phrases):
    err = capsys.readouterr().err
    assert all(p in err for p in phrases), err
    assert err.count("\n") == 1 and "Traceback" not in err


@pytest.fixture
def a_file(tmp_path):
    path = tmp_path / "a_file"
    path.write_text("not a folder")
    return path


def test_unwritable_plot_and_figure_paths_exit_2_with_one_line(tmp_path, a_file, capsys):
    """They gave tracebacks (FileNotFoundError, NotADirectoryError, FileExistsError)."""
    cases = [
        (["simulate", "--plot", str(tmp_path / "nonexistent" / "dir" / "x.png")], "does not exist"),
        (["simulate", "--plot", str(a_file / "x.png")], "is a file, not a folder"),
        (["simulate", "--plot", str(tmp_path)], "--plot must name a file"),
        (["figures", "/proc/x"], "DIR '/proc/x' cannot be created"),
        (["figures", str(a_file)], "DIR must be a folder, got the file"),
    ]
    for argv, phrase in cases:
        assert run(argv) == 2, argv
        one_line_error(capsys, f"interception {argv[0]}: error: ", phrase)
    assert not (tmp_path / "nonexistent").exists()


def test_a_plot_that_cannot_be_written_after_all_is_one_line(capsys):
    assert run(["simulate", "--duration", "0.5", "--plot", "/proc/x.png"]) == 2
    one_line_error(capsys, "interception simulate: error: ", "/proc/x.png")


def test_speed_sets_the_persons_speed(capsys):
    """simulate had no way to set the person's speed; a standing person refuses it."""
    assert main(["simulate", "--perfect-sensing", "--speed", "0.6", "--json", "--duration", "0.1"]) == 0
    assert json.loads(capsys.readouterr().out)["scenario"] == "straight"
    from interception.simulation import scenarios
    from interception.cli import build_parser
    args = build_parser().parse_args(["simulate", "--speed", "0.6"])
    assert args.speed == 0.6 and scenarios.get("straight").with_speed(args.speed).walker.speed == 0.6
    assert run(["simulate", "--target", "stationary", "--speed", "1.0"]) == 2
    one_line_error(capsys, "--speed: the person of stationary stands still")


def test_speed_of_a_recorded_person_stretches_the_episode():
    from interception.simulation import scenarios
    s = scenarios.get("recorded")
    slow = s.with_speed(s.walker.speed / 2)
    assert slow.duration == pytest.approx(2 * s.duration) == pytest.approx(slow.walker.duration)
    assert scenarios.get("straight").with_speed(0.5).duration == scenarios.get("straight").duration


def test_a_person_within_the_stand_off_is_refused_not_intercepted(capsys):
    """--d-stop 20 counted as intercepted at 0.00 s without moving."""
    assert run(["simulate", "--d-stop", "20"]) == 2
    one_line_error(capsys, "the person starts 12.04 m from the robot, within the stand-off (d_stop 20 m")
    assert run(["simulate", "--robot-start=8.5,7.5,0", "--json"]) == 2
    one_line_error(capsys, "within the stand-off (d_stop 1 m")


def test_a_short_run_reports_nothing_undefined(capsys):
    """--duration 0.01 printed "NIS nan" (and the JSON held NaN, which is not JSON) and a
    "facing error after the final turn" that never happened."""
    assert main(["simulate", "--duration", "0.01"]) == 0
    out = capsys.readouterr().out
    assert "nan" not in out.lower() and "NIS n/a" in out
    assert "after the final turn" not in out and "facing error at the end" in out
    assert main(["simulate", "--duration", "0.01", "--json"]) == 0
    text = capsys.readouterr().out
    report = json.loads(text, parse_constant=lambda c: pytest.fail(f"{c} in the JSON"))
    assert report["estimation"]["mean_nis"] is None and not report["arrived"]
    assert main(["simulate", "--target", "stationary"]) == 0
    assert "facing error after the final turn" in capsys.readouterr().out


def test_every_command_prints_its_help(capsys):
    """``--help`` of the program and of each command exits 0 with a usage line: a stray
    percent sign in a help text makes argparse raise instead."""
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    for command in [None, *sub.choices]:
        with pytest.raises(SystemExit) as ended:
            main(([command] if command else []) + ["--help"])
        assert ended.value.code == 0, command
        assert capsys.readouterr().out.startswith("usage: interception"), command
