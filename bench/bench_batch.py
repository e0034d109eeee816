"""The batch engine against the single-episode Python path, side by side in one
run (by hand: `.venv/bin/python bench/bench_batch.py [--quick] [--before TREE]`).

Episodes of 20 s at 50 Hz (1001 control steps at most) with the camera (15 Hz)
and the EKF in the loop, on three workloads:

* ``straight``, the default scenario with a 20 s limit: the episode ends when
  the robot has arrived and turned to face the person (about 7 s);
* ``chase``: a person 6 m ahead walking away at 1.4 m/s, faster than the
  robot's 1.0 m/s, never reached: every episode runs all 1001 steps;
* ``straight, latency``: ``straight`` with a camera latency of 0.1 s, whose
  late detections both paths replay (the engine's step carries the filter at
  the arriving frame's step and predicts it over the last five steps).

Engines: the Python path (:func:`simulation.simulate` with CameraEKF), and the
batch engine in casadi's virtual machine, compiled, and compiled in 2
processes (this one and a worker: the cores of the target machine). Every run uses its own seeds;
the batch engine is checked against the Python path by tests/test_batch.py.
Each seed is new to the engine, except on the line "as a sweep": a sweep runs
the same seeds (here 20) for every combination of parameters (here values of
k1), and the engine keeps each seed's random numbers (the camera's draws)
from one combination to the next.
Then where the compiled engine's time goes: the episode's inputs prepared in
numpy (the camera's random numbers, one C call an episode:
interception.simulation.draws; the walker's states on the time grid), the
casadi evaluation, and the summary (the metrics from the final state).

``--before TREE``: the engine as it was, a checkout of it (for example ``git
worktree add /tmp/before <commit>``), measured beside this one: each rate and
the breakdown alternately here and in a process that imports ``interception``
from TREE (this file's measurements use only what both have), in pairs back to
back; the ratio "now / as it was" is the median of the pairs' ratios, which a
load that changes during the run leaves nearly alone. Measured so in one run
against the engine before it (b6f78df): an angle's wrap without atan2, sin and
cos in the generated code (the step without a frame: 10 atan2, 22 sin, 19 cos
against 17, 28, 25), the Generator of each episode's seed made in C
(interception.simulation.draws) and the worker processes kept from one run to
the next (parallel_map's ``keep``).
Compiler flags measured on the chunk (chase, in one run, earlier): -O3, and
-O2 with -fno-math-errno, were no faster than -O2 (0.82x), -O1 slower
(0.75x); build.FLAGS stays -O2.

These machines are shared and noisy: each figure is the best of a few repeats.
"""

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time

import numpy as np

from interception.simulation import simulation
from interception.simulation import scenarios
from interception.batch import batch
from interception import build
from interception.people.walkers import StraightWalker

DURATION = 20.0
#: The camera latency of the last workload, s (5 control steps, replayed by both paths).
LATENCY = 0.1
#: Seeds of a measurement start here (new to the engine: none of the tests' or the scenarios').
SEED0 = 10_000_000


def workloads():
    straight = scenarios.get("straight").replace(duration=DURATION)
    chase = straight.replace(name="chase", walker=StraightWalker(start=(6.0, 1.0), heading=0.2, speed=1.4))
    return {"straight": straight, "chase": chase, "straight, latency": with_latency(straight)}


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def with_latency(scenario, latency=LATENCY):
    camera = scenario.estimation.camera.replace(latency=latency)
    return scenario.replace(name=f"{scenario.name}, latency {latency:g} s",
                            estimation=scenario.estimation.replace(camera=camera))


def python_rate(scenario, episodes, repeat):
    def go():
        for seed in range(episodes):
            s = scenario.replace(seed=seed)
            simulation.simulate(s, sensing=s.sensing())
    return episodes / best(go, repeat)


def batch_rate(scenario, episodes, engine, processes, repeat, sweep=False, seed0=SEED0):
    """Episodes per second on new seeds (from ``seed0``), or (``sweep``) as a sweep runs them:
    20 seeds for each of episodes / 20 values of k1, whose draws the engine keeps."""
    if sweep:
        gains = np.linspace(1.0, 2.0, episodes // 20)
        tasks = [(scenario.replace(seed=seed0 + seed), scenario.controller.replace(k1=k1), False)
                 for k1 in gains for seed in range(20)]
    else:
        tasks = [(scenario.replace(seed=seed0 + seed), None, False) for seed in range(episodes)]
    batch.run([(scenario.replace(seed=seed), None, False) for seed in range(batch.BATCH * processes)],
              engine, processes)  # build or load, warm up (and start the workers)
    times = []
    for r in range(repeat):
        if not sweep and r:
            tasks = [(t[0].replace(seed=t[0].seed + episodes), None, False) for t in tasks]  # new seeds again
        batch._DRAWN.clear()  # nothing kept from an earlier run
        t0 = time.perf_counter()
        batch.run(tasks, engine, processes)
        times.append(time.perf_counter() - t0)
    return len(tasks) / min(times)


def breakdown(scenario, episodes=batch.BATCH, repeat=7):
    """Per episode, ms, compiled, in one process, new seeds: preparing the inputs
    (of which the camera's draws, one C call, and the walker's states), the casadi
    evaluation, and the summary (the metrics from the final state)."""
    tasks = [batch._task((scenario.replace(seed=SEED0 + seed), None, False)) for seed in range(episodes)]
    key = batch.variant(tasks[0])
    chunks = -(-(batch.steps(tasks[0]) + 1) // batch.CHUNK)
    f = batch.rollout(key, chunks, episodes, False, "compiled")
    n = chunks * batch.CHUNK
    counts = [int(batch.frame_steps(t.config.T, t.scenario.estimation.camera.rate, n)[:batch.steps(t) + 1].sum())
              for t in tasks]
    grid = np.arange(n) * tasks[0].config.T
    states, inputs, params = (a.reshape(episodes, -1) for a in f.args)

    def draws():
        for t, c in zip(tasks, counts):
            batch.camera.episode_draws(t.scenario.seed, c)

    def walkers():
        for t in tasks:
            t.scenario.walker.states(grid)

    def prepare():
        batch._DRAWN.clear()  # new seeds
        for j, t in enumerate(tasks):
            states[j] = batch.initial_state(t, key[6])
            f.written[j] = batch.fill_inputs(t, inputs[j].reshape(n, batch.INPUTS.size), f.written[j])
            params[j] = batch.parameters(t)

    prepare()
    f()
    final = f.res[0].reshape(episodes, -1).copy()

    def summary():
        for j, t in enumerate(tasks):
            batch.summarize(t, final[j])

    per = {"prepare inputs": best(prepare, repeat), "  the camera's draws": best(draws, repeat),
           "  the walker's states": best(walkers, repeat), "casadi evaluation": best(f, repeat),
           "summary (metrics)": best(summary, repeat)}
    return {k: 1e3 * v / episodes for k, v in per.items()}


def measure(spec):
    """One measurement of ``spec`` (a dict: what, workload, and batch_rate's or breakdown's arguments)."""
    scenario = workloads()[spec["workload"]]
    if spec["what"] == "rate":
        return batch_rate(scenario, spec["episodes"], spec["engine"], spec["processes"], spec["repeat"],
                          spec.get("sweep", False), spec.get("seed0", SEED0))
    return breakdown(scenario)


def measure_in(tree, spec):
    """:func:`measure` in a process that imports ``interception`` from ``tree``."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    out = subprocess.run([sys.executable, str(pathlib.Path(__file__).resolve()), "--measure", json.dumps(spec)],
                         cwd=tree, env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.splitlines()[-1])


class Recorded(dict):
    """Rates, with the 1-minute load average when each was measured (in ``loads``)."""

    def __setitem__(self, key, value):
        self.loads[key] = os.getloadavg()[0]
        super().__setitem__(key, value)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer episodes and repeats")
    parser.add_argument("--before", metavar="TREE", help="a checkout of the engine as it was, measured beside")
    parser.add_argument("--measure", help=argparse.SUPPRESS)  # one measurement (JSON), for --before
    args = parser.parse_args(argv)
    if args.measure:
        print(json.dumps(measure(json.loads(args.measure))))
        return
    quick, before = args.quick, args.before
    compiled = build.compiler() is not None
    print(f"{DURATION:g} s episodes at 50 Hz, camera + EKF; C compiler: {build.compiler() or 'none'}; "
          f"cores: {batch.cpu_count()}; load average {os.getloadavg()[0]:.1f} (1 min)"
          + (f"; the engine as it was: {before}" if before else ""))
    for name, scenario in workloads().items():
        s = scenario.replace(seed=0)
        steps = len(simulation.simulate(s, sensing=s.sensing()).t)
        print(f"\n{name}: {steps} control steps (seed 0)")
        rates, loads = Recorded(), {}
        rates.loads = loads
        rates["python"] = python_rate(scenario, 4 if quick else 10, 1 if quick else 3)
        rates["batch, casadi VM"] = batch_rate(scenario, 128 if quick else 512, "vm", 1, 1 if quick else 3)
        paired = {}
        if compiled:
            n, repeat = (512, 3) if quick else (2048, 5)
            for processes, label in ((1, "batch, compiled"), (2, "batch, compiled, 2 processes")):
                spec = dict(what="rate", workload=name, episodes=processes * n, engine="compiled",
                            processes=processes, repeat=1)
                now, was = [], []
                for r in range(repeat):  # as it was and now in pairs back to back, on the same seeds
                    spec["seed0"] = SEED0 + 10 * r * processes * n
                    now.append(measure(spec))
                    if before:
                        was.append(measure_in(before, spec))
                rates[label] = max(now)
                if before:
                    rates["  the engine as it was" + label[len("batch, compiled"):]] = max(was)
                    paired[processes] = float(np.median(np.divide(now, was)))
            if scenario.estimation.camera.latency == 0:
                rates["  same, as a sweep (20 seeds)"] = batch_rate(scenario, 2 * n, "compiled", 2, repeat, sweep=True)
        for label, rate in rates.items():
            ratio = rate / rates["python"]
            print(f"  {label:36s} {rate:9.1f} episodes/s   {ratio:7.1f} x python   (load {loads[label]:.1f})")
        if paired:
            print(f"  now / as it was (median of {repeat} pairs measured back to back): {paired[1]:.2f}x in one "
                  f"process, {paired[2]:.2f}x in two")
        if compiled and scenario.estimation.camera.latency == 0:
            print("  compiled, per episode in one process (ms; ratio to the casadi evaluation now):")
            spec = dict(what="breakdown", workload=name)
            parts = [measure(spec) for _ in range(2)]
            parts = {k: min(p[k] for p in parts) for k in parts[0]}
            if before:
                was = [measure_in(before, spec) for _ in range(2)]
                was = {k: min(p[k] for p in was) for k in was[0]}
            for label, ms in parts.items():
                line = f"    {label:30s} {ms:7.3f} ms   {ms / parts['casadi evaluation']:5.2f}"
                if before:
                    line += f"   as it was {was[label]:7.3f} ms   {was[label] / parts['casadi evaluation']:5.2f}"
                print(line)
            total = parts["prepare inputs"] + parts["casadi evaluation"] + parts["summary (metrics)"]
            print(f"    casadi's share now {parts['casadi evaluation'] / total:.0%}", end="")
            if before:
                was_total = was["prepare inputs"] + was["casadi evaluation"] + was["summary (metrics)"]
                print(f"; as it was / now: these parts of an episode {was_total / total:.2f}x, casadi evaluation "
                      f"{was['casadi evaluation'] / parts['casadi evaluation']:.2f}x, inputs "
                      f"{was['prepare inputs'] / parts['prepare inputs']:.2f}x", end="")
            print()
    print("\ngoal: >= 2000 episodes/s through the batch engine on 2 cores for new seeds")


if __name__ == "__main__":
    main()
