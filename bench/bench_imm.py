"""The tracked IMM on the batch engine against the readable path, side by side
in one run (by hand: `.venv/bin/python bench/bench_imm.py [--quick]`).

Workloads, with the camera and the sensing model ``imm`` (``TrackedIMM``):

* Table I: the four walkers, 20 seeds each, the default design with
  prediction (``interception table --design ours --prediction-model imm``'s
  "with" rows);
* the shipped recordings: every person with a track of 12 s or more, seed =
  person id (``interception pedestrians FILE --prediction-model imm``).

Each workload runs through :func:`experiments.run_many` (the readable loop:
``simulate`` with ``CameraEKF`` and filterpy's ``IMMEstimator``) and through
:func:`batch.run` (compiled, the chunk built or loaded before the clock
starts), with the same worker processes; the ratio of the two times is the
figure. The results of both are compared metric by metric (they must agree to
1e-9, as tests/test_batch_imm.py holds them), and the figures are printed with
the constant-velocity EKF's (``cv``, batch engine) beside them.

These machines are shared and noisy: compare the ratios, not the times.
"""

import argparse
import math
import time

import numpy as np

from interception.batch import batch
from interception.comparison import experiments
from interception.people import pedestrians
from interception.simulation import metrics, scenarios


def with_model(scenario, model):
    return scenario.replace(estimation=scenario.estimation.replace(model=model))


def table_tasks(model, seeds):
    tasks = []
    for walker in scenarios.TABLE_I:
        s = with_model(scenarios.get(walker), model)
        tasks += [(s.replace(seed=seed), s.controller.replace(predict=True), False) for seed in range(seeds)]
    return tasks


def recording_tasks(recording, model, people=None):
    ids = pedestrians.people(recording, 12.0)[:people]
    return [(s, s.controller, False) for s in (with_model(scenarios.recorded(recording, p, seed=p, min_duration=12.0),
                                                          model) for p in ids)]


def largest_difference(a, b):
    """The largest difference of the numeric metrics of two lists of results (and
    whether every other entry is equal)."""
    worst, same = 0.0, True
    for x, y in zip(a, b, strict=True):
        for key, value in x.items():
            other = y[key]
            if isinstance(value, float) and not isinstance(value, bool) and other is not None:
                if math.isfinite(value) or math.isfinite(other):
                    worst = max(worst, abs(value - other))
            elif key != "tracked_fraction":
                same = same and value == other
        same = same and math.isclose(x["tracked_fraction"] or 0, y["tracked_fraction"] or 0, abs_tol=1e-12)
    return worst, same


def timed(fn):
    t0 = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - t0


def table_figures(results, seeds):
    rows = []
    for i, walker in enumerate(scenarios.TABLE_I):
        runs = results[i * seeds:(i + 1) * seeds]
        arrived = [abs(r["approach_angle_error_deg"]) for r in runs if r["arrived"]]
        rows.append(f"{walker} {np.mean(arrived):.1f} deg {100 * np.mean([r['intercepted'] for r in runs]):.0f} %")
    return "; ".join(rows)


def recording_figures(results):
    wins = sum(bool(r["intercepted"]) for r in results)
    closest = min(r["min_distance_robot_moving_m"] for r in results if r["min_distance_robot_moving_m"] is not None)
    return f"{wins}/{len(results)} intercepted, closest while moving {closest:.2f} m"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="4 seeds and 6 people per recording")
    parser.add_argument("--processes", type=int, default=experiments.PROCESSES, help="worker processes, both engines")
    args = parser.parse_args(argv)
    seeds, people = (4, 6) if args.quick else (20, None)
    workloads = {"Table I": (lambda m: table_tasks(m, seeds), lambda r: table_figures(r, seeds))}
    for recording in pedestrians.RECORDINGS:
        workloads[recording] = ((lambda m, rec=recording: recording_tasks(rec, m, people)), recording_figures)
    print(f"camera + IMM, readable loop vs batch engine, {args.processes} processes each")
    for name, (make, figures) in workloads.items():
        tasks = make("imm")
        batch.run(tasks[:2], processes=1)  # build or load the chunk before the clock starts
        fast, t_batch = timed(lambda: batch.run(tasks, processes=args.processes))
        slow, t_readable = timed(lambda: experiments.run_many(tasks, args.processes, progress=False))
        worst, same = largest_difference(fast, slow)
        cv = batch.run(make("cv"), processes=args.processes)
        print(f"\n{name}: {len(tasks)} episodes")
        print(f"  readable {t_readable:8.1f} s   batch {t_batch:6.2f} s   batch / readable: "
              f"{t_readable / t_batch:6.1f} x faster")
        print(f"  results: largest metric difference {worst:.1e}, other entries equal: {same}")
        print(f"  imm, readable: {figures(slow)}")
        print(f"  imm, batch:    {figures(fast)}")
        print(f"  cv,  batch:    {figures(cv)}")
        failures = metrics.aggregate(fast)["failure_counts"]
        print(f"  imm failures: {', '.join(f'{k} {v}' for k, v in failures.items() if v) or 'none'}")


if __name__ == "__main__":
    main()
