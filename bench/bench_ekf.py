"""One EKF step (predict + gated update), filterpy against the generated casadi
step, side by side in one run (run by hand: `.venv/bin/python bench/bench_ekf.py`).

* TargetEKF: filterpy's ExtendedKalmanFilter fed by the generated model
  (predict, then update with gating), from the same state every time;
* the casadi step function (ekf_step.step_function) called with numpy
  arguments, and through preallocated buffers (NumpyFunction);
* the casadi step over a whole episode: mapaccum over 1000 steps, one call.

These machines are noisy: compare the ratios printed at the end, not absolute times.
"""

import numpy as np
from timing import best

from interception.estimation import ekf_step
from interception import generated as G
from interception.estimation.ekf import FilterConfig, TargetEKF


def main():
    x = np.array([0.2, -1.1, 6.0, 1.5])
    P = np.diag([0.3, 0.3, 0.05, 0.05])
    v, omega, T = 0.5, 0.8, 0.02
    rows = []
    for measurement in ("range-bearing", "cartesian"):
        config = FilterConfig(measurement=measurement)
        ekf = TargetEKF(config)
        ekf.set_state(x, P)
        start = ekf.snapshot()
        prior = np.array([float(o) for o in G.relative_step(*x, v, omega, T)])
        h = np.array([float(o) for o in G.measure_range_bearing(*prior)]) if measurement == "range-bearing" \
            else prior[2:]
        z = h + np.array([0.05, 0.01])
        noise = np.array(config.noise) if measurement == "range-bearing" else 0.01 * np.eye(2)
        R = None if measurement == "range-bearing" else noise

        def filterpy_step():
            ekf.restore(start)
            ekf.predict(v, omega, T)
            ekf.update(z, R)

        step = ekf_step.step_function(config.process, measurement)
        fast = ekf_step.NumpyFunction(step)
        args = (x, P, z, noise, 1.0, v, omega, T, config.q, config.gate, config.clutter)
        steps = 1000
        episode = step.mapaccum("episode", steps, 2)  # x and P carried from step to step
        columns = [np.tile(np.reshape(a, (-1, 1), order="F") if np.ndim(a) == 1 else np.asarray(a), (1, steps))
                   if np.ndim(a) else np.full((1, steps), a) for a in args[2:]]
        episode(x, P, *columns)  # build it once
        rows.append((measurement, {
            "filterpy (TargetEKF)": best(filterpy_step, number=2000),
            "casadi step, numpy args": best(lambda: step(*args), number=2000),
            "casadi step, buffers": best(lambda: fast(*args), number=2000),
            "casadi mapaccum, per step": tuple(t / steps for t in best(lambda: episode(x, P, *columns), repeat=5)),
        }))

    print(f"{'what':44s} {'best':>10s} {'median':>10s}")
    for measurement, timings in rows:
        for name, (b, m) in timings.items():
            print(f"{measurement + ': ' + name:44s} {b * 1e6:7.1f} us {m * 1e6:7.1f} us")
    print()
    for measurement, timings in rows:
        ref = timings["filterpy (TargetEKF)"][0]
        print(f"{measurement}: filterpy / casadi (numpy args) {ref / timings['casadi step, numpy args'][0]:.1f}, "
              f"filterpy / casadi (buffers) {ref / timings['casadi step, buffers'][0]:.1f}, "
              f"filterpy / casadi mapaccum per step {ref / timings['casadi mapaccum, per step'][0]:.0f}")


if __name__ == "__main__":
    main()
