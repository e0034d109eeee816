"""One control step of a robot loop (the EKF and the controller), from Python
and in C, side by side in one run (by hand: `.venv/bin/python bench/bench_step.py`).

* the controller: ``InterceptionController.__call__`` as it is (one vector
  argument through casadi's FunctionBuffer), against the policy Function
  called with its scalar arguments as the call was before (plain call);
* the EKF: ``TargetEKF.predict`` + ``update`` (filterpy, the readable path),
  ``FastTargetEKF.predict`` + ``update`` (the same filter through the generated
  steps on casadi buffers), and its casadi step (``ekf_step.step_function``)
  through buffers;
* a robot loop's step in Python on a running filter: the filter's predict +
  update, its estimate and track, and the controller call on them, with
  filterpy, with the fast filter as it was (the track's bearings, sigma_pos
  and the last confirmed position's move as plain casadi calls, the policy in
  casadi's virtual machine), and as it is (those from the filter's buffers,
  the filter's steps and the policy compiled to C: ``FastTargetEKF(config,
  "compiled")``, ``InterceptionController(config, engine="compiled")``);
  the EKF rows above restore the filter's state before each step;
* both in one step: the C library's step from Python
  (``interception.export.c.Step``, casadi's virtual machine through a buffer),
  and in C (``interception export c``, built with the Makefile's flags, timed
  by a small C program over the default episode's log, repeated).

These machines are shared and noisy: each figure is the best of a few repeats;
compare the ratios.
"""

import pathlib
import shutil
import subprocess
import tempfile

import numpy as np
from timing import best

from interception.estimation import ekf_step
from interception import ControllerConfig, InterceptionController, build
from interception.estimation.ekf import FastTargetEKF, FilterConfig, TargetEKF, TrackMemory
from interception.export import c


class FastTargetEKFBefore(FastTargetEKF):
    """FastTargetEKF as it was: its track's bearings and sigma_pos, and the move of
    the last confirmed position in each predict, as plain casadi calls."""

    track = TargetEKF.track
    bearing = TrackMemory.bearing
    confirmed_bearing = TrackMemory.confirmed_bearing
    sigma_pos = TargetEKF.sigma_pos
    _move_confirmed = TrackMemory._move_confirmed

TIMER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "interception.h"

#define MAX_STEPS 5000

static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
    static double t[MAX_STEPS], depth[MAX_STEPS], bearing[MAX_STEPS], v_odom[MAX_STEPS], w_odom[MAX_STEPS];
    static int detected[MAX_STEPS];
    double v, w, best = 1e9, sum = 0.0;
    int mode, n = 0, r, k;
    char header[256];
    FILE *log = fopen(argc > 1 ? argv[1] : "episode.csv", "r");
    interception_config config;
    interception_t ctrl;
    interception_output out;
    if (log == NULL || fgets(header, sizeof header, log) == NULL) return 2;
    while (n < MAX_STEPS && fscanf(log, "%lf,%d,%lf,%lf,%lf,%lf,%lf,%lf,%d", &t[n], &detected[n], &depth[n],
                                   &bearing[n], &v_odom[n], &w_odom[n], &v, &w, &mode) == 9) n++;
    fclose(log);
    interception_config_default(&config);
    if (interception_init(&ctrl, &config) != 0) return 2;
    for (r = 0; r < 200; r++) {
        double start = now(), elapsed;
        interception_reset(&ctrl);
        for (k = 0; k < n; k++) {
            interception_detection d;
            d.depth = depth[k];
            d.bearing = bearing[k];
            interception_step(&ctrl, detected[k] ? &d : NULL, v_odom[k], w_odom[k], &out);
            sum += out.v;
        }
        elapsed = (now() - start) / n;
        if (elapsed < best) best = elapsed;
    }
    printf("%.6g %d %g\n", best, n, sum);
    return 0;
}
"""


def c_step_time(directory):
    """Best seconds per step of the C library over the default episode's log, or None without a compiler."""
    if shutil.which("cc") is None or shutil.which("make") is None:
        return None
    c.export(directory, build=True)
    (directory / "timer.c").write_text(TIMER)
    subprocess.run(["cc", *c.CFLAGS, "-I", str(directory), "-o", str(directory / "timer"), str(directory / "timer.c"),
                    str(directory / "libinterception.a"), "-lm"], check=True)
    out = subprocess.run([str(directory / "timer"), str(directory / "episode.csv")], capture_output=True, text=True,
                         check=True).stdout.split()
    return float(out[0])


def main():
    controller = InterceptionController(ControllerConfig())
    policy = controller._function
    # estimate, last, stopped, track; then (after the parameters) the re-acquire bearing and the turn rate
    head, after = (6.0, 3.0, 0.0, -1.2, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0), (0.46, 0.0)
    args = (*head, *controller.parameters, *after)

    def plain_call():  # the call as it was: casadi converts every scalar argument
        return [float(o) for o in policy(*args)]

    assert plain_call() == controller._fast(*head, *after)  # the same numbers

    ekf = TargetEKF(FilterConfig())
    ekf.update([6.0, 0.4])
    ekf.predict(0.5, 0.2, 0.02)
    start = ekf.snapshot()

    def filterpy_step():
        ekf.restore(start)
        ekf.predict(0.5, 0.2, 0.02)
        ekf.update([6.05, 0.41])

    fast_ekf = FastTargetEKF(FilterConfig())
    fast_ekf.restore(start)

    def fast_step():
        fast_ekf.restore(start)
        fast_ekf.predict(0.5, 0.2, 0.02)
        fast_ekf.update([6.05, 0.41])

    filterpy_step()
    fast_step()
    assert np.allclose(ekf.x, fast_ekf.x, rtol=0, atol=1e-12)  # the same numbers

    def loop_step(f, control=controller):
        """A robot loop's step on a running filter (no restore): predict, update, control on the track."""
        f.restore(start)

        def step():
            f.predict(0.5, 0.2, 0.02)
            f.update([6.05, 0.41])
            return control(*f.estimate(), **f.track())
        return step

    engine = "compiled" if build.compiler() else "vm"
    compiled = InterceptionController(ControllerConfig(), engine=engine)
    assert np.allclose(compiled._fast(*head, *after), controller._fast(*head, *after), rtol=0, atol=1e-12)
    before, now = FastTargetEKFBefore(FilterConfig()), FastTargetEKF(FilterConfig(), engine)
    for f in (before, now):
        f.restore(start)
    for _ in range(20):  # the same numbers, to rounding
        want, got = loop_step(before)(), loop_step(now, compiled)()
        assert want.mode == got.mode and np.allclose(want[:2], got[:2], rtol=0, atol=1e-12)
        assert np.allclose(list(before.track().values()), list(now.track().values()), rtol=0, atol=1e-12)

    def track_step(cls, *engine):
        """The filter's part of a loop's step, from the same state: predict, update, estimate, track."""
        f = cls(FilterConfig(), *engine)

        def step():
            f.restore(start)
            f.predict(0.5, 0.2, 0.02)
            f.update([6.05, 0.41])
            return f.estimate(), f.track()
        return step

    config = FilterConfig()
    step = ekf_step.NumpyFunction(ekf_step.step_function())
    x, P = ekf.x, ekf.P
    z, noise = np.array([6.05, 0.41]), np.array(config.noise)
    q, gate, clutter = config.q, config.gate, config.clutter  # (computed once, as TargetEKF does)

    log = c.episode_log()
    python_step = c.Step()
    detections = [(r[2], r[3]) if r[1] else None for r in log]
    odometry = [(r[4], r[5]) for r in log]

    def episode_steps():
        python_step.reset()
        for d, o in zip(detections, odometry):
            python_step(d, o)

    rows = [
        ("controller: InterceptionController call", best(lambda: controller(6.0, 3.0, 0.0, -1.2), repeat=7,
                                                         number=2000)),
        ("controller: policy, scalar arguments (before)", best(plain_call, repeat=7, number=2000)),
        ("EKF: TargetEKF predict + update (filterpy)", best(filterpy_step, repeat=7, number=500)),
        ("EKF: FastTargetEKF predict + update", best(fast_step, repeat=7, number=2000)),
        ("EKF: casadi step through buffers", best(lambda: step(x, P, z, noise, 1.0, 0.5, 0.2, 0.02, q, gate, clutter),
                                              repeat=7, number=2000)),
        ("loop step: controller + TargetEKF (filterpy)", best(loop_step(TargetEKF(FilterConfig())), repeat=7,
                                                              number=500)),
        ("loop step: controller + FastTargetEKF, before", best(loop_step(FastTargetEKFBefore(FilterConfig())),
                                                               repeat=7, number=2000)),
        ("loop step: controller + FastTargetEKF, now", best(loop_step(FastTargetEKF(FilterConfig(), engine), compiled),
                                                            repeat=7, number=2000)),
        (f"controller: InterceptionController call, {engine}", best(lambda: compiled(6.0, 3.0, 0.0, -1.2),
                                                                    repeat=7, number=2000)),
        ("EKF: FastTargetEKF predict + update + track, before", best(track_step(FastTargetEKFBefore), repeat=7,
                                                                     number=2000)),
        ("EKF: FastTargetEKF predict + update + track, now", best(track_step(FastTargetEKF, engine), repeat=7,
                                                                  number=2000)),
    ]
    per_step = best(episode_steps, repeat=7)
    rows.append(("EKF + controller: export.c.Step from Python", (per_step[0] / len(log), per_step[1] / len(log))))
    with tempfile.TemporaryDirectory() as work:
        seconds = c_step_time(pathlib.Path(work))
    if seconds is not None:
        rows.append(("EKF + controller: the C library (-O2)", (seconds, seconds)))
    print(f"{'what':52s} {'best':>10s} {'median':>10s}")
    for name, (b, m) in rows:
        print(f"{name:52s} {b * 1e6:8.2f} us {m * 1e6:8.2f} us")
    times = {name: b for name, (b, _) in rows}
    print()
    print(f"controller, before / now:                   {rows[1][1][0] / rows[0][1][0]:.1f}x")
    print(f"EKF, filterpy / casadi buffers:             {rows[2][1][0] / rows[4][1][0]:.1f}x")
    ekf_ratio = times["EKF: TargetEKF predict + update (filterpy)"] / times["EKF: FastTargetEKF predict + update"]
    print(f"EKF, TargetEKF / FastTargetEKF:             {ekf_ratio:.1f}x")
    loop_now = times["loop step: controller + FastTargetEKF, now"]
    print(f"loop step, filterpy / fast filter now:      "
          f"{times['loop step: controller + TargetEKF (filterpy)'] / loop_now:.1f}x")
    print(f"loop step, fast filter before / now:        "
          f"{times['loop step: controller + FastTargetEKF, before'] / loop_now:.1f}x")
    print(f"controller, virtual machine / {engine}:      "
          f"{times['controller: InterceptionController call'] / times[f'controller: InterceptionController call, {engine}']:.1f}x")
    print(f"EKF + track, before / now:                  "
          f"{times['EKF: FastTargetEKF predict + update + track, before'] / times['EKF: FastTargetEKF predict + update + track, now']:.1f}x")
    if seconds is not None:
        python_step = times["EKF + controller: export.c.Step from Python"]
        print(f"EKF + controller, Python buffer / C:        {python_step / seconds:.1f}x")
        readable = rows[0][1][0] + rows[2][1][0]
        print(f"readable Python (controller + filterpy) / C: {readable / seconds:.0f}x")


if __name__ == "__main__":
    main()
