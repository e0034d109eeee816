"""The C library: it builds with -std=c99 -Wall -Wextra -Werror, allocates
nothing, follows the Functions' names, refuses bad input, and over whole
episodes commands what the Python path commands, to 1e-12; with the
constant-velocity EKF and with the IMM and the fading turn (one build each,
shared by the test workers)."""

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from interception import build
from interception.batch import episode_step, imm_step
from interception.control import policy as _policy
from interception.estimation.imm import SENSING_MODELS
from interception.cli import main
from interception.export import c

TOLERANCE = 1e-12
#: Whole episodes: the default scenario over seeds, and walkers that weave, turn back and stop
#: (the same controller and filter settings as the default, which the example uses).
EPISODES = [("straight", seed) for seed in (0, 1, 2, 3)] + [("sine-high", 1), ("u-turn", 2), ("stop-and-go", 3)]
#: The libraries built: (the sensing's model, the controller's turn_fade, 1/s).
LIBRARIES = {"cv": ("cv", 0.0), "imm-fade": ("imm", 0.5)}
#: With the IMM and the fading turn: the default walker and the circle walker, several seeds.
IMM_EPISODES = [("straight", seed) for seed in (0, 1, 2)] + [("circle", seed) for seed in (4, 5, 6)]


def _toolchain():
    missing = [tool for tool in ("cc", "make", "nm") if shutil.which(tool) is None]
    if missing:
        if os.environ.get("CI"):
            pytest.fail(f"the C export needs {', '.join(missing)} in CI")
        pytest.skip(f"no {', '.join(missing)} on this machine")


def _scenario(name, library):
    return c.with_model(c.scenarios.get(name), *LIBRARIES[library])


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The library of a name of ``LIBRARIES``, exported and built once for all test workers
    (in their common temporary folder) with the Makefile's flags and -pedantic: the
    directory and the build's messages."""
    _toolchain()
    shared = tmp_path_factory.getbasetemp().parent

    def get(name):
        directory = shared / f"c-{name}"
        with build._locked(shared / f"c-{name}.build"):
            if not (directory / "messages.txt").exists():
                c.export(directory, c.with_model(None, *LIBRARIES[name]))
                result = subprocess.run(["make", "-C", str(directory),
                                         "CFLAGS=" + " ".join((*c.CFLAGS, "-pedantic"))],
                                        capture_output=True, text=True)
                assert result.returncode == 0, result.stderr
                (directory / "messages.txt").write_text(result.stderr)
        return directory
    return get


@pytest.fixture(scope="module", params=list(LIBRARIES))
def library(request, built):
    return built(request.param)


def _run_example(directory, log):
    result = subprocess.run([str(directory / "example"), str(log)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    out = np.array([[float(x) for x in line.split()] for line in result.stdout.splitlines()])
    return out, result.stderr


def test_the_makefile_builds_with_the_strict_flags(library):
    makefile = (library / "Makefile").read_text()
    assert "CFLAGS ?= " + " ".join(c.CFLAGS) in makefile
    assert (library / "libinterception.a").exists() and (library / "example").exists()
    # Built from scratch with the Makefile's flags and -pedantic given explicitly: no warning is tolerated.
    assert "warning" not in (library / "messages.txt").read_text()


@pytest.mark.parametrize("name,seed", EPISODES)
def test_commands_equal_the_python_path_over_whole_episodes(built, tmp_path, name, seed):
    library = built("cv")
    scenario = _scenario(name, "cv")
    assert all(np.array_equal(a, b) for a, b in zip(c.defaults(scenario), c.defaults(_scenario("straight", "cv"))))
    # simulate(): the camera, filterpy's EKF, InterceptionController
    rows = c.episode_log(scenario, seed=seed)
    assert rows[:, 1].sum() > 50 and (rows[:, 1] == 0).any()  # detections and misses both occur
    assert (rows[:, 8] == _policy.STOP).any()  # the episode reaches the stop
    log = tmp_path / "episode.csv"
    c.write_log(rows, log)
    out, report = _run_example(library, log)
    assert out.shape == (len(rows), 4)
    np.testing.assert_array_equal(out[:, 0], np.round(rows[:, 0], 3))
    assert np.abs(out[:, 1:3] - rows[:, 6:8]).max() <= TOLERANCE
    np.testing.assert_array_equal(out[:, 3], rows[:, 8])
    assert "0 modes differ" in report


@pytest.mark.parametrize("name,seed", IMM_EPISODES)
def test_the_imm_library_is_its_step_and_its_filter_the_python_path(built, tmp_path, name, seed):
    """The C library of the IMM, whose turn rate the goal is predicted with, fading at 0.5/s,
    over whole episodes: its commands are those of the casadi Function it is generated from
    (:class:`c.Step`) to 1e-12, and that Function's estimates and modes are the Python path's
    (``simulate`` with ``CameraEKF``'s filterpy IMM and ``InterceptionController`` given the
    track's omega_t), the estimates to 1e-12 at every step.

    The commands themselves are not held to the Python path's to 1e-12: filterpy's numpy
    products and casadi's round differently (the estimates agree to about 1e-14), and
    near the arrival the out-of-reach heading turns omega by up to a few hundred (rad/s)
    per m/s of estimated velocity (1200 with the band of 2 % it first had: circle walker,
    seed 4, at 5.98 s), so the commands of the two paths there differ by up to about 2e-12."""
    from interception.export.record import record

    library = built("imm-fade")
    scenario = _scenario(name, "imm-fade").replace(seed=seed)
    assert all(np.array_equal(a, b) for a, b in zip(c.defaults(scenario), c.defaults(_scenario("straight", "imm-fade"))))
    recording = record(scenario)
    rows = c.log_rows(recording)
    assert rows[:, 1].sum() > 50 and (rows[:, 1] == 0).any()
    assert (rows[:, 8] == _policy.STOP).any()
    log = tmp_path / "episode.csv"
    c.write_log(rows, log)
    out, report = _run_example(library, log)
    assert out.shape == (len(rows), 4)
    np.testing.assert_array_equal(out[:, 3], rows[:, 8])
    assert "0 modes differ" in report
    step = c.Step(scenario)
    commands, estimates = [], []
    for r in rows:
        commands.append(step((r[2], r[3]) if r[1] else None, (r[4], r[5]))[:2])
        estimates.append(step.estimate)
    assert np.abs(out[:, 1:3] - np.array(commands)).max() <= TOLERANCE
    assert np.abs(np.array(estimates) - recording.episode.estimate).max() <= TOLERANCE
    if name == "circle":  # the turn rate reaches the goal: the constant-velocity EKF's library commands otherwise
        cv = c.episode_log(c.with_model(c.scenarios.get(name), "cv", 0.5), seed=seed)
        n = min(len(cv), len(rows))
        assert np.abs(cv[:n, 6:8] - rows[:n, 6:8]).max() > 0.01


@pytest.mark.parametrize("model,fade", [("imm", 0.0), ("ct", 0.5)])
def test_the_other_turning_steps_equal_the_python_path(model, fade):
    """The IMM with the turn kept, and the turning walker's EKF alone with the fading
    turn: the step in casadi's virtual machine (what the C library compiles) over a circle
    walker's episode."""
    scenario = c.with_model(c.scenarios.get("circle"), model, fade)
    assert c.variant(scenario)[1] == ("fade" if fade else "target") and c.variant(scenario)[6] == model
    rows = c.episode_log(scenario)
    step = c.Step(scenario)
    out = np.array([step((r[2], r[3]) if r[1] else None, (r[4], r[5]))[:2] for r in rows])
    assert np.abs(out - rows[:, 6:8]).max() <= TOLERANCE
    assert (rows[:, 8] == _policy.STOP).any()


def test_the_default_episode_ships_with_the_library(library):
    out, report = _run_example(library, library / "episode.csv")
    rows = np.loadtxt(library / "episode.csv", delimiter=",", skiprows=1)
    assert np.abs(out[:, 1:3] - rows[:, 6:8]).max() <= TOLERANCE
    assert f"{len(rows)} steps" in report


def test_the_python_buffer_path_is_the_same_step():
    rows = c.episode_log(seed=5)
    step = c.Step()
    out = np.array([step((r[2], r[3]) if r[1] else None, (r[4], r[5]))[:2] for r in rows])
    assert np.abs(out - rows[:, 6:8]).max() <= TOLERANCE
    step.reset()  # a new interception starts from the same state
    assert step((rows[0, 2], rows[0, 3]), (0.0, 0.0))[:2] == tuple(out[0])


def test_no_motion_before_the_first_detection():
    step = c.Step()
    for _ in range(5):  # nobody seen yet: stand still, and latch nothing
        assert step(None, (0.0, 0.0)) == (0.0, 0.0, "stop") and not step.tracked
    v, omega, mode = step((6.0, 0.4), (0.0, 0.0))
    assert mode == "approach" and v > 0 and step.tracked


def test_no_heap_and_only_libm(library):
    symbols = subprocess.run(["nm", "-u", str(library / "libinterception.a")], capture_output=True, text=True,
                             check=True).stdout.split()
    defined = subprocess.run(["nm", "--defined-only", str(library / "libinterception.a")], capture_output=True,
                             text=True, check=True).stdout.split()
    undefined = {s for s in symbols if not s.endswith(":") and s not in ("U", "w")} - set(defined)
    assert not undefined & {"malloc", "calloc", "realloc", "free"}
    libm = {"sin", "cos", "tan", "atan2", "sqrt", "fabs", "fmin", "fmax", "exp", "log", "floor", "fmod", "pow",
            "remainder", "sincos", "atan", "asin", "acos", "copysign", "sinh", "cosh", "tanh", "round", "ceil", "trunc",
            "expm1"}
    assert undefined - libm - {"memcpy"} == set(), undefined
    for name in (*c.GENERATED, "interception.c"):
        includes = set(re.findall(r"#include <([^>]+)>", (library / name).read_text()))
        assert includes <= {"math.h", "string.h", "stddef.h"}, (name, includes)


def test_the_configuration_follows_the_functions_names(library):
    header = (library / "interception_config.h").read_text()
    model, fade = LIBRARIES[library.name.removeprefix("c-")]
    scenario = c.with_model(model=model, turn_fade=fade)
    fields = re.findall(r"^    double (\w+);", header, re.M)
    assert fields == list(c.parameter_layout(model).names)
    assert set(_policy.PARAMETERS) <= set(fields)
    filter_parameters = episode_step.FILTER_PARAMETERS if model == "cv" else imm_step.FILTER_PARAMETERS
    assert set(filter_parameters.names) <= set(fields)
    assert ("q_cv" in fields) == (model != "cv") and ("q" in fields) == (model == "cv")
    step = c.step_function(*c.variant(scenario))
    assert step.name_in() == list(c.INPUTS) and step.name_out() == list(c.OUTPUTS)
    memory = int(re.search(r"#define INTERCEPTION_N_MEMORY (\d+)", header).group(1))
    control = episode_step.control_function(*c.variant(scenario)[:4], turning=model != "cv")
    assert memory == step.numel_in(0) == c.memory_layout(control, model).size
    for i, mode in enumerate(_policy.MODES):
        assert f"#define INTERCEPTION_{mode.upper()} {i}" in header
    # The header says which filter and which prediction it was generated for.
    assert f"#define INTERCEPTION_PREDICTION_MODEL INTERCEPTION_MODEL_{model.upper()}" in header
    assert f"#define INTERCEPTION_FADING_TURN {int(fade > 0)}" in header
    assert re.search(r"^    int prediction_model;", header, re.M)
    # The defaults are the Python package's.
    p, _ = c.defaults(scenario)
    values = dict(zip(c.parameter_layout(model).names, p))
    assert values["k1"] == scenario.controller.k1 and values["turn_fade"] == fade


CHECKS = r"""
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "interception.h"

int main(void) {
    interception_config config;
    interception_t ctrl;
    interception_output out;
    interception_detection d = {6.0, 0.4}, bad = {-1.0, 0.0};
    double before[INTERCEPTION_N_MEMORY];
    interception_config_default(&config);
    config.k1 = -1.0;
    printf("%d %s\n", interception_init(&ctrl, &config), interception_config_check(&config));
    interception_config_default(&config);
    config.brake = 1.0 / config.T;
    printf("%d %s\n", interception_init(&ctrl, &config), interception_config_check(&config));
    interception_config_default(&config);
    config.INTERCEPTION_Q = NAN;
    printf("%d %s\n", interception_init(&ctrl, &config), interception_config_check(&config));
    interception_config_default(&config);
    printf("%d\n", interception_init(&ctrl, &config));
    printf("%d\n", interception_step(&ctrl, &d, 0.0, 0.0, &out));
    memcpy(before, ctrl.memory, sizeof before);
    printf("%d\n", interception_step(&ctrl, &bad, 0.0, 0.0, &out));
    printf("%d\n", interception_step(&ctrl, &d, INFINITY, 0.0, &out));
    printf("%d\n", memcmp(before, ctrl.memory, sizeof before) == 0);
    printf("%d %d\n", interception_step(&ctrl, NULL, out.v, out.omega, &out), out.tracked);
    interception_reset(&ctrl);
    interception_step(&ctrl, NULL, 0.0, 0.0, &out);
    printf("%g %g %d %d\n", out.v, out.omega, out.mode, out.tracked);
    interception_step(&ctrl, &d, 0.0, 0.0, &out);
    printf("%d %d %d\n", out.v > 0.0, out.mode, out.tracked);
    interception_config_default(&config);
    config.prediction_model = INTERCEPTION_PREDICTION_MODEL == INTERCEPTION_MODEL_CV ? INTERCEPTION_MODEL_IMM
                                                                                   : INTERCEPTION_MODEL_CV;
    printf("%d %s\n", interception_init(&ctrl, &config), interception_config_check(&config));
    interception_config_default(&config);
    config.turn_fade = INTERCEPTION_FADING_TURN ? -1.0 : 0.5;
    printf("%d %s\n", interception_init(&ctrl, &config), interception_config_check(&config));
    return 0;
}
"""


def test_bad_input_is_refused_and_changes_nothing(library, tmp_path):
    model, _ = LIBRARIES[library.name.removeprefix("c-")]
    (tmp_path / "checks.c").write_text(CHECKS.replace("INTERCEPTION_Q", "q" if model == "cv" else "q_cv"))
    exe = tmp_path / "checks"
    subprocess.run(["cc", *c.CFLAGS, "-I", str(library), "-o", str(exe), str(tmp_path / "checks.c"),
                    str(library / "libinterception.a"), "-lm"], check=True, capture_output=True)
    lines = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    assert lines[0] == "-1 k1 must be a finite number > 0"
    assert lines[1] == "-1 brake must be a finite number > 0 and < 1/T"
    model, fade = LIBRARIES[library.name.removeprefix("c-")]
    assert lines[2] == f"-1 {'q' if model == 'cv' else 'q_cv'} must be a finite number >= 0"
    assert lines[3:8] == ["0", "0", "-2", "-3", "1"]
    assert lines[8] == "0 1"
    assert lines[9] == f"0 0 {_policy.STOP} 0"  # before the first detection: still, and not latched
    assert lines[10] == f"1 {_policy.APPROACH} 1"
    assert lines[11] == (f"-1 prediction_model must be INTERCEPTION_MODEL_{model.upper()}: the library was generated "
                         f"for the {model} filter (export it again with "
                         + " or ".join(f"--prediction-model {m}" for m in SENSING_MODELS if m != model)
                         + " for another)")
    assert lines[12] == ("-1 turn_fade must be a finite number >= 0 and <= 10" if fade else
                         "-1 turn_fade must be 0: the library predicts a turn kept for ever (export it again with "
                         "--turn-fade RATE for a fading one)")


def test_check_names_stale_c(tmp_path, monkeypatch):
    assert c.check() == []  # the committed manifest is up to date
    recorded = json.loads(c.MANIFEST.read_text())
    assert {name.split("/")[0] for name in recorded["files"]} == set(c.CHECKED) >= {"cv", "imm", "imm-fade"}
    recorded["files"][f"imm/{c.NAME}.c"] = "0" * 64
    recorded["files"][f"imm-fade/{c.NAME}.c"] = "0" * 64
    del recorded["files"]["cv/interception_config.h"]
    recorded["files"]["cv/gone.c"] = "0" * 64
    stale = tmp_path / "manifest.json"
    stale.write_text(json.dumps(recorded))
    monkeypatch.setattr(c, "MANIFEST", stale)
    assert sorted(c.check()) == sorted([
        f"C export imm/{c.NAME}.c: stale (the Functions it is generated from changed)",
        f"C export imm-fade/{c.NAME}.c: stale (the Functions it is generated from changed)",
        "C export cv/interception_config.h: not in the manifest",
        "C export cv/gone.c: in the manifest but no longer generated"])


def test_generation_is_deterministic():
    assert c.sources() == c.sources()
    imm = c.with_model(model="imm", turn_fade=0.5)
    assert c.sources(imm) == c.sources(imm) != c.sources(c.with_model(model="imm", turn_fade=0.0))


def test_cli_export(tmp_path, capsys):
    _toolchain()
    assert main(["export", "c", str(tmp_path / "lib")]) == 0
    assert "interception.h" in capsys.readouterr().out
    assert sorted(p.name for p in (tmp_path / "lib").iterdir()) == sorted(
        [*c.GENERATED, *c.HAND_WRITTEN, "episode.csv"])
    file = tmp_path / "file"
    file.write_text("")
    assert main(["export", "c", str(file)]) == 2
    assert "DIR must be a directory" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["export", "fortran", str(tmp_path)])
    assert exit_.value.code == 2
    # The filter and the fading turn the library is generated for.
    assert main(["export", "c", str(tmp_path / "imm"), "--prediction-model", "imm", "--turn-fade", "0.25"]) == 0
    header = (tmp_path / "imm" / "interception_config.h").read_text()
    assert "#define INTERCEPTION_PREDICTION_MODEL INTERCEPTION_MODEL_IMM" in header
    assert "#define INTERCEPTION_FADING_TURN 1" in header
    assert "c->turn_fade = 0.25;" in (tmp_path / "imm" / "interception_config.c").read_text()
    capsys.readouterr()
    for bad in ("-0.1", "11", "nan"):
        with pytest.raises(SystemExit) as exit_:
            main(["export", "c", str(tmp_path / "bad"), "--turn-fade", bad])
        assert exit_.value.code == 2
        assert f"argument --turn-fade: must be a finite number >= 0 and <= 10, got '{bad}'" in capsys.readouterr().err


def test_the_imm_of_three_models_exports_and_replays_its_episode(tmp_path, capsys):
    """``--prediction-model imm3``: the IMM with the steady turn as C, built, its example
    replaying the default episode with the Python path's commands to 1e-11, every mode alike."""
    _toolchain()
    assert main(["export", "c", str(tmp_path / "imm3"), "--prediction-model", "imm3", "--build"]) == 0
    out = capsys.readouterr().out
    difference = float(re.search(r"largest difference from the Python commands (\S+);", out).group(1))
    assert difference <= 1e-11 and "; 0 modes differ" in out
    header = (tmp_path / "imm3" / "interception_config.h").read_text()
    assert "#define INTERCEPTION_PREDICTION_MODEL INTERCEPTION_MODEL_IMM3" in header
    assert "q_st" in header and "sojourn_st" in header
