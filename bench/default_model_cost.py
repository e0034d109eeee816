"""What each candidate for the default sensing model costs, side by side in one run.

Usage: python bench/default_model_cost.py [--processes N]

Candidates: ``cv`` (eq. 7's EKF, the default controller), ``imm`` (the tracked IMM of the
straight and the turning walker) and ``imm-fade`` (the IMM, ``turn_fade`` 0.5 1/s: the
policy's fading variant). Figures:

* a robot loop's step in Python on a running filter (predict, update, the controller on the
  estimate and the track), the filter and the policy as the simulation runs them (the
  constant-velocity EKF through its generated steps, ``FastTargetEKF``; the IMM through
  filterpy, ``TrackedIMM``), the policy compiled to C; best of a few rounds, interleaved;
* the readable loop (``simulation.simulate``) on Table I's four walkers, a few seeds each,
  one process: episodes per second;
* the batch engine: the compiled chunk's build time in a fresh cache directory (in a
  subprocess, so that nothing is loaded from the cache), then Table I's 80 episodes and both
  recordings' 105 people with ``--processes`` workers, the chunk loaded: episodes per second.

The C library's step is ``bench/bench_c_step.py``. These machines are shared and noisy:
compare the ratios to ``cv``.
"""

import argparse
import os
import subprocess
import sys
import tempfile
import time

from timing import best

from interception import ControllerConfig, InterceptionController, build
from interception.batch import batch
from interception.comparison import experiments
from interception.people import pedestrians
from interception.simulation import scenarios

#: name: (the sensing's model, turn_fade 1/s)
CANDIDATES = {"cv": ("cv", 0.0), "imm": ("imm", 0.0), "imm-fade": ("imm", 0.5)}


def with_candidate(scenario, name):
    model, fade = CANDIDATES[name]
    return scenario.replace(estimation=scenario.estimation.replace(model=model),
                            controller=scenario.controller.replace(turn_fade=fade))


def loop_step(name, engine):
    """A running loop's step: the filter's predict and update, the controller on its track."""
    from interception.simulation.sensing import _tracker

    scenario = with_candidate(scenarios.get("straight"), name)
    f = _tracker(scenario.estimation, fast=True, engine=engine)
    control = InterceptionController(scenario.controller, engine=engine)
    f.update([6.0, 0.4])
    f.predict(0.5, 0.2, 0.02)
    f.update([6.0, 0.41])

    def step():
        f.predict(0.5, 0.2, 0.02)
        f.update([6.05, 0.41])
        return control(*f.estimate(), **f.track())
    step()
    return step


def table_tasks(name, seeds):
    out = []
    for walker in scenarios.TABLE_I:
        s = with_candidate(scenarios.get(walker), name)
        out += [(s.replace(seed=seed), s.controller, False) for seed in range(seeds)]
    return out


def recording_tasks(name):
    return [(s, s.controller, False) for s in (with_candidate(scenarios.recorded(n, p, seed=p, min_duration=12.0), name)
                                                for n in pedestrians.RECORDINGS for p in pedestrians.people(n, 12.0))]


def build_time(name):
    """Seconds to build the chunk of ``name``'s Table I episodes in a fresh cache (this script, in a subprocess)."""
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, INTERCEPTION_CACHE=cache)
        out = subprocess.run([sys.executable, __file__, "--build-only", name], env=env, check=True,
                             capture_output=True, text=True)
    return float(out.stdout.split()[-1])


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--build-only", metavar="NAME", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.build_only:
        task = batch._task(table_tasks(args.build_only, 1)[0])
        t0 = time.perf_counter()
        batch.chunk(batch.variant(task), False, "auto")
        print(time.perf_counter() - t0)
        return
    engine = "compiled" if build.compiler() else "vm"
    steps = {name: loop_step(name, engine) for name in CANDIDATES}
    times = {name: [] for name in CANDIDATES}
    for _ in range(5):
        for name, step in steps.items():
            times[name].append(best(step, repeat=3, number=2000)[0])
    step_us = {name: 1e6 * min(t) for name, t in times.items()}
    print("| candidate | loop step, Python | readable loop | chunk build | batch, Table I | batch, recordings |")
    print("|---|---|---|---|---|---|")
    rows = {}
    for name in CANDIDATES:
        tasks = table_tasks(name, 2)
        experiments.run_many(tasks[:1], 1, progress=False)
        t0 = time.perf_counter()
        experiments.run_many(tasks, 1, progress=False)
        readable = len(tasks) / (time.perf_counter() - t0)
        built = build_time(name)
        table, recorded = table_tasks(name, 20), recording_tasks(name)
        batch.run(table[:1] + recorded[:1], processes=1)  # the chunks loaded before the clock starts
        t0 = time.perf_counter()
        batch.run(table, processes=args.processes)
        on_table = len(table) / (time.perf_counter() - t0)
        t0 = time.perf_counter()
        batch.run(recorded, processes=args.processes)
        on_recorded = len(recorded) / (time.perf_counter() - t0)
        rows[name] = (step_us[name], readable, built, on_table, on_recorded)
        print(f"| {name} | {step_us[name]:.0f} us ({step_us[name] / step_us['cv']:.1f}) "
              f"| {readable:.2f} episodes/s ({readable / rows['cv'][1]:.2f}) "
              f"| {built:.1f} s ({built / rows['cv'][2]:.1f}) "
              f"| {on_table:.0f} episodes/s ({on_table / rows['cv'][3]:.2f}) "
              f"| {on_recorded:.0f} episodes/s ({on_recorded / rows['cv'][4]:.2f}) |", flush=True)


if __name__ == "__main__":
    main()
