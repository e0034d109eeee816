"""The C library: it builds with -std=c99 -Wall -Wextra -Werror, allocates
nothing, follows the Functions' names, refuses bad input, and over whole
episodes commands what the Python path commands, to 1e-12."""

import json
import os
import re
import shutil
import subprocess

import numpy as np
import pytest

from interception.batch import episode_step
from interception.control import policy as _policy
from interception.cli import main
from interception.export import c

TOLERANCE = 1e-12
#: Whole episodes: the default scenario over seeds, and walkers that weave, turn back and stop
#: (the same controller and filter settings as the default, which the example uses).
EPISODES = [("straight", seed) for seed in (0, 1, 2, 3)] + [("sine-high", 1), ("u-turn", 2), ("stop-and-go", 3)]


def _toolchain():
    missing = [tool for tool in ("cc", "make", "nm") if shutil.which(tool) is None]
    if missing:
        if os.environ.get("CI"):
            pytest.fail(f"the C export needs {', '.join(missing)} in CI")
        pytest.skip(f"no {', '.join(missing)} on this machine")


@pytest.fixture(scope="module")
def library(tmp_path_factory):
    _toolchain()
    directory = tmp_path_factory.mktemp("c")
    c.export(directory, build=True)
    return directory


def _run_example(directory, log):
    result = subprocess.run([str(directory / "example"), str(log)], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    out = np.array([[float(x) for x in line.split()] for line in result.stdout.splitlines()])
    return out, result.stderr


def test_the_makefile_builds_with_the_strict_flags(library):
    makefile = (library / "Makefile").read_text()
    assert "CFLAGS ?= " + " ".join(c.CFLAGS) in makefile
    assert (library / "libinterception.a").exists() and (library / "example").exists()
    # Built again from scratch with the flags given explicitly: no warning is tolerated.
    subprocess.run(["make", "-s", "-C", str(library), "clean"], check=True, capture_output=True)
    result = subprocess.run(["make", "-C", str(library), "CFLAGS=" + " ".join((*c.CFLAGS, "-pedantic"))],
                            capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "warning" not in result.stderr


@pytest.mark.parametrize("name,seed", EPISODES)
def test_commands_equal_the_python_path_over_whole_episodes(library, tmp_path, name, seed):
    scenario = c.scenarios.get(name)
    assert all(np.array_equal(a, b) for a, b in zip(c.defaults(scenario), c.defaults()))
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
            "remainder", "sincos", "atan", "asin", "acos", "copysign", "sinh", "cosh", "tanh", "round", "ceil", "trunc"}
    assert undefined - libm - {"memcpy"} == set(), undefined
    for name in (*c.GENERATED, "interception.c"):
        includes = set(re.findall(r"#include <([^>]+)>", (library / name).read_text()))
        assert includes <= {"math.h", "string.h", "stddef.h"}, (name, includes)


def test_the_configuration_follows_the_functions_names(library):
    header = (library / "interception_config.h").read_text()
    fields = re.findall(r"^    double (\w+);", header, re.M)
    assert fields == list(c.parameter_layout().names)
    assert set(_policy.PARAMETERS) <= set(fields)
    assert set(episode_step.FILTER_PARAMETERS.names) <= set(fields)
    step = c.step_function()
    assert step.name_in() == list(c.INPUTS) and step.name_out() == list(c.OUTPUTS)
    memory = int(re.search(r"#define INTERCEPTION_N_MEMORY (\d+)", header).group(1))
    assert memory == step.numel_in(0) == c.memory_layout(episode_step.control_function()).size
    for i, mode in enumerate(_policy.MODES):
        assert f"#define INTERCEPTION_{mode.upper()} {i}" in header
    # The defaults are the Python package's.
    p, _ = c.defaults()
    config = c.scenarios.get(c.scenarios.DEFAULT).controller
    assert dict(zip(c.parameter_layout().names, p))["k1"] == config.k1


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
    config.q = NAN;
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
    return 0;
}
"""


def test_bad_input_is_refused_and_changes_nothing(library, tmp_path):
    (tmp_path / "checks.c").write_text(CHECKS)
    exe = tmp_path / "checks"
    subprocess.run(["cc", *c.CFLAGS, "-I", str(library), "-o", str(exe), str(tmp_path / "checks.c"),
                    str(library / "libinterception.a"), "-lm"], check=True, capture_output=True)
    lines = subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.splitlines()
    assert lines[0] == "-1 k1 must be a finite number > 0"
    assert lines[1] == "-1 brake must be a finite number > 0 and < 1/T"
    assert lines[2] == "-1 q must be a finite number >= 0"
    assert lines[3:8] == ["0", "0", "-2", "-3", "1"]
    assert lines[8] == "0 1"
    assert lines[9] == f"0 0 {_policy.STOP} 0"  # before the first detection: still, and not latched
    assert lines[10] == f"1 {_policy.APPROACH} 1"


def test_check_names_stale_c(tmp_path, monkeypatch):
    assert c.check() == []  # the committed manifest is up to date
    recorded = json.loads(c.MANIFEST.read_text())
    recorded["files"][f"{c.NAME}.c"] = "0" * 64
    del recorded["files"]["interception_config.h"]
    recorded["files"]["gone.c"] = "0" * 64
    stale = tmp_path / "manifest.json"
    stale.write_text(json.dumps(recorded))
    monkeypatch.setattr(c, "MANIFEST", stale)
    assert sorted(c.check()) == sorted([
        f"C export {c.NAME}.c: stale (the Functions it is generated from changed)",
        "C export interception_config.h: not in the manifest",
        "C export gone.c: in the manifest but no longer generated"])


def test_generation_is_deterministic():
    assert c.sources() == c.sources()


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
