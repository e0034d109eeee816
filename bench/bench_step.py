"""One control step of a robot loop (the EKF and the controller), from Python
and in C, side by side in one run (by hand: `.venv/bin/python bench/bench_step.py`).

* the controller: ``InterceptionController.__call__`` as it is (one vector
  argument through casadi's FunctionBuffer), against the policy Function
  called with its scalar arguments as the call was before (plain call);
  compiled, against the call as it was until the last change
  (``ControllerBefore``: the full policy with its turning goal also for
  omega_t = 0, no common subexpressions shared, numpy's indexed assignment of
  the inputs), for a straight walker (omega_t = 0, the constant-velocity
  filter's case) and a turning one, and in the loop step below;
* the EKF: ``TargetEKF.predict`` + ``update`` (filterpy, the readable path),
  ``FastTargetEKF.predict`` + ``update`` (the same filter through the generated
  steps on casadi buffers), and its casadi step (``ekf_step.step_function``)
  through buffers;
* a robot loop's step in Python on a running filter: the filter's predict +
  update, its estimate and track, and the controller call on them, with
  filterpy, with the fast filter as it was (``FastTargetEKFBefore``: a
  buffer call for the predict, one for the update, one for the track's
  bearings and sigma_pos, each result copied out) and as it is (the predict
  held and fused with the update into one call that also gives the track's
  outputs, on one flat state vector read and written in place), both with
  the filter's steps and the policy compiled to C (``FastTargetEKF(config,
  "compiled")``, ``InterceptionController(config, engine="compiled")``);
  the EKF rows above restore the filter's state before each step, the
  "running" rows do not;
* both in one step: the C library's step from Python
  (``interception.export.c.Step``, casadi's virtual machine through a buffer),
  and in C (``interception export c``, built with the Makefile's flags, timed
  by a small C program over the default episode's log, repeated).

These machines are shared and noisy: each figure is the best of a few repeats;
compare the ratios.
"""

import math
import pathlib
import shutil
import subprocess
import tempfile

import casadi as ca
import numpy as np
from timing import best

from interception.estimation import ekf_step
from interception import ControllerConfig, InterceptionController, build
from interception.estimation.ekf import NO_TRACK, FastTargetEKF, FilterConfig, TargetEKF, _Call
from interception.export import c
from interception.control.controller import MAX_POSITION, MAX_SPEED, MAX_TURN_RATE, NO_BEARING, Command
from interception.control.policy import MODES


class _SplitMoments:
    """x, P and the last confirmed position in three arrays, as FastTargetEKFBefore keeps them."""

    __slots__ = ("flat_x", "flat_P", "held", "holding")

    def __init__(self):
        self.flat_x, self.flat_P, self.held, self.holding = np.zeros(4), np.eye(4).ravel(order="F"), np.zeros(2), False

    x = property(lambda self: self.flat_x.reshape(4, 1), lambda self, value: self.flat_x.__setitem__(
        slice(None), np.ravel(value)))
    P = property(lambda self: self.flat_P.reshape(4, 4, order="F"), lambda self, value: self.flat_P.__setitem__(
        slice(None), np.ravel(value, order="F")))


class FastTargetEKFBefore(TargetEKF):
    """FastTargetEKF as it was: a call for the predict (and the move of the last
    confirmed position), one for the gated update, one for the track's bearings
    and sigma_pos, each copied out of its buffers; TargetEKF's checks and
    bookkeeping around them."""

    def __init__(self, config=None, engine="vm"):
        self._moments = _SplitMoments()
        super().__init__(config)
        c, m = self.config, self._moments
        state = {"x": m.flat_x, "P": m.flat_P, "held": m.held}

        def call(function):
            return _Call(build.compiled(function, engine), **state)
        self._fast_predict = call(ekf_step.coast_function(c.process))
        self._fast_update = call(ekf_step.update_function(c.measurement))
        self._fast_track = call(ekf_step.track_function())
        self._fast_predict.args[5][0] = c.q
        self._fast_update.args[3][:] = c.noise

    def _new_filter(self):
        self._kf = self._moments
        self._kf.x, self._kf.P = np.zeros((4, 1)), np.eye(4)

    @property
    def confirmed_position(self):
        m = self._moments
        return (float(m.held[0]), float(m.held[1])) if m.holding else None

    @confirmed_position.setter
    def confirmed_position(self, value):
        m = self._moments
        m.holding = value is not None
        if m.holding:
            m.held[:] = value

    def _move_confirmed(self, v, omega, T):
        if self._moments.holding:
            self._moments.held[:] = self._fast_predict.res[2]

    def _track_call(self):
        f = self._fast_track
        f()
        return f.res[0][0], f.res[1][0], f.res[2][0], f.res[3][0], f.res[4][0]

    def track(self):
        bearing, held_bearing, sigma, sigma_r, sigma_c = self._track_call()
        has_track, since, window = self.has_track, self.since_accepted, self.config.confirm_window
        holding = self._moments.holding
        if (has_track and since <= window) or (self.initialised and not holding):
            aim = float(bearing)
        else:
            aim = float(held_bearing) if holding else NO_TRACK
        confirmed = has_track and self.hits >= self.config.confirm_hits and since <= window
        return {"track_age": float(since) if has_track else NO_TRACK, "track_confirmed": float(confirmed),
                "sigma_pos": float(sigma) if self.initialised else NO_TRACK,
                "sigma_r": float(sigma_r) if self.initialised else NO_TRACK,
                "sigma_c": float(sigma_c) if self.initialised else NO_TRACK, "reacquire_bearing": aim}

    _checked_z = FastTargetEKF._checked_z

    def _propagate(self, v, omega, T):
        f, kf = self._fast_predict, self._kf
        a = f.args
        a[2][0], a[3][0], a[4][0] = v, omega, T
        f()
        kf.flat_x[:] = f.res[0]
        kf.flat_P[:] = f.res[1]

    def _gated(self, z, R):
        f = self._fast_update
        f.args[2][0], f.args[2][1] = z
        f()
        return float(f.res[2][0]), float(f.res[3][0]), None

    def _correct(self, z, innovation):
        f, kf = self._fast_update, self._kf
        if not f.res[4][0]:
            raise ValueError("the update would make P indefinite; it was not applied")
        kf.flat_x[:] = f.res[0]
        kf.flat_P[:] = f.res[1]


class ControllerBefore:
    """InterceptionController.__call__ as it was: the full policy (its turning goal
    evaluated for omega_t = 0 too) without common subexpressions shared, its
    inputs written by numpy's indexed assignment, the Command built by keyword."""

    def __init__(self, config, engine):
        self.controller = InterceptionController(config)
        function = self.controller._function
        x = ca.SX.sym("x", function.n_in())
        vector = build.compiled(ca.Function(f"{function.name()}_vector_before", [x],
                                            [ca.vertcat(*function.call(ca.vertsplit(x)))]), engine)
        n, tail, after = function.n_in(), self.controller.parameters, 2
        self._args, self._res = np.zeros(n), np.zeros(function.n_out())
        head = n - len(tail) - after
        self._args[head:head + len(tail)] = tail
        self._free = np.r_[0:head, head + len(tail):n]
        self._buffer, self._evaluate = vector.buffer()
        self._buffer.set_arg(0, memoryview(self._args))
        self._buffer.set_res(0, memoryview(self._res))
        self._last, self._stopped = (0.0, 0.0), False

    def __call__(self, xi1, xi2, vtx_R, vty_R, track_age=0.0, track_confirmed=True, sigma_pos=0.0,
                 reacquire_bearing=NO_BEARING, omega_t=0.0, sigma_r=0.0, sigma_c=0.0):
        x = (float(xi1), float(xi2), float(vtx_R), float(vty_R), float(track_age), float(sigma_pos),
             float(reacquire_bearing), float(omega_t), float(sigma_r), float(sigma_c))
        if not (abs(x[0]) <= MAX_POSITION and abs(x[1]) <= MAX_POSITION and abs(x[2]) <= MAX_SPEED
                and abs(x[3]) <= MAX_SPEED and 0.0 <= x[4] < math.inf and 0.0 <= x[5] < math.inf
                and abs(x[6]) < math.inf and abs(x[7]) <= MAX_TURN_RATE):
            raise ValueError("out of range")
        last = self._last
        self._args[self._free] = (x[0], x[1], x[2], x[3], last[0], last[1], float(self._stopped), x[4],
                                  float(bool(track_confirmed)), x[5], x[8], x[9], x[6], x[7])
        self._evaluate()
        out = self._res.tolist()
        cmd = Command(out[0], out[1], MODES[int(out[2])], *out[3:])
        self._last = (cmd.v, cmd.omega)
        self._stopped = cmd.mode == "stop"
        return cmd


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
    # estimate, last, stopped, track (policy.TRACK); then (after the parameters) the re-acquire bearing and the turn rate
    head, after = (6.0, 3.0, 0.0, -1.2, 0.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0), (0.46, 0.0)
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
    compiled_before = ControllerBefore(ControllerConfig(), engine)
    for omega_t in (0.0, 0.3, -0.0):  # the same numbers, to the last bit
        for _ in range(3):
            assert compiled(-6.0, -0.0, 0.0, -1.2, omega_t=omega_t) == compiled_before(-6.0, -0.0, 0.0, -1.2,
                                                                                       omega_t=omega_t)
    compiled.reset()
    compiled_before = ControllerBefore(ControllerConfig(), engine)
    before, now = FastTargetEKFBefore(FilterConfig(), engine), FastTargetEKF(FilterConfig(), engine)
    for f in (before, now):
        f.restore(start)
    for _ in range(20):  # the same numbers, to rounding
        want, got = loop_step(before, compiled_before)(), loop_step(now, compiled)()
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

    def running_step(f):
        """The filter's part of a loop's step on a running filter (no restore)."""
        f.restore(start)

        def step():
            f.predict(0.5, 0.2, 0.02)
            status = f.update([6.05, 0.41]).status
            return f.estimate(), f.track(), status
        return step

    running = [running_step(cls(FilterConfig(), engine)) for cls in (FastTargetEKFBefore, FastTargetEKF)]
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
        ("loop step: controller + FastTargetEKF, before", best(loop_step(FastTargetEKFBefore(FilterConfig(), engine),
                                                                         compiled), repeat=7, number=2000)),
        ("loop step: controller + FastTargetEKF, now", best(loop_step(FastTargetEKF(FilterConfig(), engine), compiled),
                                                            repeat=7, number=2000)),
        (f"controller: InterceptionController call, {engine}", best(lambda: compiled(6.0, 3.0, 0.0, -1.2),
                                                                    repeat=7, number=2000)),
        (f"controller: the call as it was, {engine}", best(lambda: compiled_before(6.0, 3.0, 0.0, -1.2),
                                                            repeat=7, number=2000)),
        (f"controller: call, {engine}, turning (omega_t 0.3)",
         best(lambda: compiled(6.0, 3.0, 0.0, -1.2, omega_t=0.3), repeat=7, number=2000)),
        (f"controller: as it was, {engine}, turning",
         best(lambda: compiled_before(6.0, 3.0, 0.0, -1.2, omega_t=0.3), repeat=7, number=2000)),
        ("loop step: controller + FastTargetEKF, the call as it was",
         best(loop_step(FastTargetEKF(FilterConfig(), engine), compiled_before), repeat=7, number=2000)),
        ("EKF: FastTargetEKF predict + update + track, before", best(track_step(FastTargetEKFBefore), repeat=7,
                                                                     number=2000)),
        ("EKF: FastTargetEKF predict + update + track, now", best(track_step(FastTargetEKF, engine), repeat=7,
                                                                  number=2000)),
        ("EKF, running: predict, update, estimate, track, before", best(running[0], repeat=7, number=2000)),
        ("EKF, running: predict, update, estimate, track, now", best(running[1], repeat=7, number=2000)),
    ]
    assert [r()[2] for r in running] == ["accepted"] * 2  # the rows above timed accepted updates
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
    call = f"controller: InterceptionController call, {engine}"
    print(f"controller call ({engine}), as it was / now: "
          f"{times[f'controller: the call as it was, {engine}'] / times[call]:.1f}x; turning: "
          f"{times[f'controller: as it was, {engine}, turning'] / times[f'controller: call, {engine}, turning (omega_t 0.3)']:.1f}x")
    print(f"loop step, the call as it was / now:        "
          f"{times['loop step: controller + FastTargetEKF, the call as it was'] / loop_now:.1f}x")
    print(f"EKF + track, before / now:                  "
          f"{times['EKF: FastTargetEKF predict + update + track, before'] / times['EKF: FastTargetEKF predict + update + track, now']:.1f}x")
    running = "EKF, running: predict, update, estimate, track"
    print(f"EKF, running, before / now:                 {times[f'{running}, before'] / times[f'{running}, now']:.1f}x")
    if seconds is not None:
        python_step = times["EKF + controller: export.c.Step from Python"]
        print(f"EKF + controller, Python buffer / C:        {python_step / seconds:.1f}x")
        readable = rows[0][1][0] + rows[2][1][0]
        print(f"readable Python (controller + filterpy) / C: {readable / seconds:.0f}x")


if __name__ == "__main__":
    main()
