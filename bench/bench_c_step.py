"""The C library's step with each filter, side by side in one run (by hand:
`.venv/bin/python bench/bench_c_step.py`).

For the libraries of ``interception export c`` with the constant-velocity EKF
(``--prediction-model cv``), the IMM (``imm``) and the IMM with the fading turn
(``imm --turn-fade 0.5``): the generated C's size, the build time (the Makefile's
``-O2``) and the best time per step of ``bench_step.TIMER`` (the default episode,
repeated 200 times, best pass) over one log, the constant-velocity library's
default episode (the same detections and odometry for all three), the three run
in turn several times and the best kept. Also, per library, the same steps
through its casadi Function from Python (``c.Step``, the virtual machine).

These machines are shared and noisy: compare the ratios to the cv library.
"""

import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

from bench_step import TIMER
from timing import best

from interception.export import c

#: name: (the sensing's model, turn_fade 1/s)
LIBRARIES = {"cv": ("cv", 0.0), "imm": ("imm", 0.0), "imm-fade": ("imm", 0.5)}
ROUNDS = 3


def build(directory, model, fade):
    """Export and build one library and its timer; (seconds to build, bytes of the generated step)."""
    c.export(directory, c.with_model(None, model, fade))
    start = time.perf_counter()
    c.make(directory)
    seconds = time.perf_counter() - start
    (directory / "timer.c").write_text(TIMER)
    subprocess.run(["cc", *c.CFLAGS, "-I", str(directory), "-o", str(directory / "timer"), str(directory / "timer.c"),
                    str(directory / "libinterception.a"), "-lm"], check=True)
    return seconds, (directory / f"{c.NAME}.c").stat().st_size


def step_time(directory, log):
    out = subprocess.run([str(directory / "timer"), str(log)], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[0])


def python_step_time(model, fade, rows):
    step = c.Step(c.with_model(None, model, fade))
    inputs = [((r[2], r[3]) if r[1] else None, (r[4], r[5])) for r in rows]

    def episode():
        step.reset()
        for d, o in inputs:
            step(d, o)
    return best(episode, repeat=3)[0] / len(rows)


def main():
    if shutil.which("cc") is None or shutil.which("make") is None:
        sys.exit("needs cc and make")
    with tempfile.TemporaryDirectory() as work:
        work = pathlib.Path(work)
        built = {}
        for name, (model, fade) in LIBRARIES.items():
            built[name] = build(work / name, model, fade)
        log = work / "cv" / "episode.csv"
        rows = c.episode_log()
        times = {name: float("inf") for name in LIBRARIES}
        for _ in range(ROUNDS):
            for name in LIBRARIES:
                times[name] = min(times[name], step_time(work / name, log))
        python = {name: python_step_time(*LIBRARIES[name], rows) for name in LIBRARIES}
    print(f"{len(rows)} steps of the default episode, best of {ROUNDS} rounds")
    print(f"{'library':10s} {'step.c':>9s} {'build':>8s} {'C step':>10s} {'/ cv':>6s} {'Step (VM)':>11s} {'/ cv':>6s}")
    for name in LIBRARIES:
        seconds, size = built[name]
        print(f"{name:10s} {size / 1e3:7.0f}kB {seconds:7.1f}s {times[name] * 1e6:8.2f}us "
              f"{times[name] / times['cv']:5.1f}x {python[name] * 1e6:9.1f}us {python[name] / python['cv']:5.1f}x")


if __name__ == "__main__":
    main()
