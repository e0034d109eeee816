"""The batch engine against the single-episode Python path, side by side in one
run (by hand: `.venv/bin/python bench/bench_batch.py [--quick]`).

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

The engine as it was beside today's, in the same run, alternately (the lines
"the engine as it was" and the casadi evaluation "as it was", checked equal;
the ratio "now / as it was" is the median of the ratios of pairs measured back
to back, which a load that changes during the run leaves nearly alone):
the chunk was a ``mapaccum`` of one step that selected the whole step (also at
a frame once the camera had locked on) or the step without a frame or none,
each step's state copied out of the step and into the accumulated outputs,
the parameters repeated per step; and the walker's states were computed and
written for every episode. Today the chunk's steps are written out one after
the other in blocks of ten (the blocks rolled out by ``mapaccum``), each
selected Function writing the state where the next reads it,
with a step for a frame of an acquired camera (without the lock-on's part);
and a walker's states are computed once per walker object and grid, and not
written again into a buffer that holds them (``batch.fill_inputs``).
Compiler flags measured on the chunk (chase, in one run, earlier): -O3, and
-O2 with -fno-math-errno, were no faster than -O2 (0.82x), -O1 slower
(0.75x); build.FLAGS stays -O2.

These machines are shared and noisy: each figure is the best of a few repeats.
"""

import argparse
import contextlib
import functools
import os
import time

import casadi as ca
import numpy as np

from interception.simulation import simulation
from interception.simulation import scenarios
from interception.batch import batch
from interception import build
from interception.people.walkers import StraightWalker

DURATION = 20.0
#: The camera latency of the last workload, s (5 control steps, replayed by both paths).
LATENCY = 0.1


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


def batch_rate(scenario, episodes, engine, processes, repeat, sweep=False):
    """Episodes per second on new seeds, or (``sweep``) as a sweep runs them:
    20 seeds for each of episodes / 20 values of k1, whose draws the engine keeps."""
    if sweep:
        gains = np.linspace(1.0, 2.0, episodes // 20)
        tasks = [(scenario.replace(seed=seed), scenario.controller.replace(k1=k1), False)
                 for k1 in gains for seed in range(20)]
    else:
        tasks = [(scenario.replace(seed=seed), None, False) for seed in range(episodes)]
    batch.run(tasks[:batch.BATCH], engine)  # build or load, and warm up

    def go():
        batch._DRAWN.clear()  # nothing kept from an earlier run
        batch.run(tasks, engine, processes)
    return len(tasks) / best(go, repeat)


@functools.cache
def chunk_before(variant):
    """The compiled chunk as it was: a ``mapaccum`` of one step, which selects the
    whole step (at a frame too) or the reduced step (without a frame; with
    latency, where no detection arrives) or none, each step's state copied
    out of the step and into the accumulated outputs, the parameters repeated
    per step."""
    step = batch.episode_step.step_function(*variant[:-1], controller=batch.interceptor_function(variant[-1]))
    layout = batch.episode_step.state_layout(variant[6])
    s, u, p = (ca.SX.sym(n, L.size) for n, L in (("s", layout), ("u", batch.INPUTS), ("p", batch.PARAMETERS)))
    name = step.name().replace("episode_step", "chunk_before")

    def stepped(state, inputs, label, function=step):
        return ca.Function(f"{name}_{label}", [s, u, p], [function(state, inputs, p)[0]], {"cse": True})

    s_on, u_on = batch._fixed(s, batch.STATE.slice("done"), 0), batch._fixed(u, batch.INPUTS.slice("live"), 1)
    live = stepped(s_on, u_on, "live")
    S, U, P = ca.MX.sym("s", layout.size), ca.MX.sym("u", batch.INPUTS.size), ca.MX.sym("p", batch.PARAMETERS.size)
    acquired = S[layout.slice("acquired")] == 1
    if variant[6] == "camera-ekf-latency":
        quiet = batch.episode_step.step_function(*variant[:-1], controller=batch.interceptor_function(variant[-1]),
                                                 quiet=True)
        other = stepped(batch._fixed(s_on, layout.slice("acquired"), 1), u_on, "quiet", quiet)
        arrives = batch.episode_step.arriving_detection(S, P[batch.PARAMETERS.slice("lag")])
        reduced = ca.logic_and(acquired, arrives == 0)
    else:
        other = stepped(batch._fixed(s_on, layout.slice("acquired"), 1),
                        batch._fixed(u_on, batch.INPUTS.slice("frame"), 0), "coast")
        reduced = ca.logic_and(acquired, U[batch.INPUTS.slice("frame")] == 0)
    select = ca.Function.conditional(f"{name}_select", [live, other], ca.Function(f"{name}_idle", [s, u, p], [s]))
    ended = ca.logic_not(ca.logic_and(S[batch.STATE.slice("done")] == 0, U[batch.INPUTS.slice("live")] == 1))
    one = ca.Function(f"{name}_one", [S, U, P], select.call([ca.if_else(ended, 2, ca.if_else(reduced, 1, 0)), S, U, P]))
    S0, UU = ca.MX.sym("state", layout.size), ca.MX.sym("inputs", batch.INPUTS.size, batch.CHUNK)
    out = one.mapaccum(batch.CHUNK).call([S0, UU, ca.repmat(P, 1, batch.CHUNK)])
    return build.compiled(ca.Function(name, [S0, UU, P], [out[0][:, -1]]), "compiled")


@functools.lru_cache(maxsize=16)
def rollout_before(variant, chunks, episodes, rows=False, engine="compiled"):
    """batch.rollout as it was: the chunks of :func:`chunk_before`, those after the episode's end skipped."""
    assert not rows and engine == "compiled"
    c = chunk_before(variant)
    size = batch.episode_step.state_layout(variant[6]).size
    s, u = ca.MX.sym("s", size), ca.MX.sym("u", batch.INPUTS.size, batch.CHUNK)
    p = ca.MX.sym("p", batch.PARAMETERS.size)
    skip = ca.Function.conditional(f"{c.name()}_skip", [c], ca.Function("idle", [s, u, p], [s]))
    once = ca.Function(f"{c.name()}_once", [s, u, p], skip.call([s[batch.STATE.slice("done")], s, u, p]))
    S0, U, P = ca.MX.sym("s", size), ca.MX.sym("u", batch.INPUTS.size, batch.CHUNK * chunks), \
        ca.MX.sym("p", batch.PARAMETERS.size)
    out = once.mapaccum(chunks).call([S0, U, ca.repmat(P, 1, chunks)])
    return batch._Buffered(ca.Function(f"episode_before_{chunks}", [S0, U, P], [out[0][:, -1]]), episodes)


def fill_before(task, out, written=None):
    """The inputs as they were prepared: the walker's states computed and written for every episode."""
    n = out.shape[0]
    T, last = task.config.T, batch.steps(task)
    cam = None if task.perfect else task.scenario.estimation.camera
    key = (T, n, last, None, ()) if cam is None else (T, n, last, cam.rate, cam.occlusions)
    static, t, frame_rows, count = batch._static_inputs(*key)
    if written != key:
        out[:] = static
    position, velocity = task.scenario.walker.states(t)
    out[:, batch._IN["person"]] = position
    out[:, batch._IN["person_velocity"]] = velocity
    if cam is not None:
        drawn = batch._draws(task.scenario.seed, count)
        out[0, batch._IN["draws"]] = drawn[0]
        out[frame_rows, batch._IN["draws"]] = drawn[1:]
    return key


@contextlib.contextmanager
def engine_before():
    """batch.run on the rollout and the inputs as they were, in this process."""
    now = batch.rollout, batch.fill_inputs
    batch.rollout, batch.fill_inputs = rollout_before, fill_before
    try:
        yield
    finally:
        batch.rollout, batch.fill_inputs = now


def breakdown(scenario, episodes=batch.BATCH, repeat=7):
    """Per episode, ms, compiled, in one process, new seeds: preparing the inputs
    (as it was: the walker's states computed for every episode; now: once per
    walker), of which the camera's draws (one C call) and the walker's states, the
    casadi evaluation (as it was and now, checked equal), and the summary (the
    metrics from the final state)."""
    tasks = [batch._task((scenario.replace(seed=seed), None, False)) for seed in range(episodes)]
    key = batch.variant(tasks[0])
    chunks = -(-(batch.steps(tasks[0]) + 1) // batch.CHUNK)
    f, g = batch.rollout(key, chunks, episodes, False, "compiled"), rollout_before(key, chunks, episodes)
    n = chunks * batch.CHUNK
    counts = [int(batch.frame_steps(t.config.T, t.scenario.estimation.camera.rate, n)[:batch.steps(t) + 1].sum())
              for t in tasks]
    grid = np.arange(n) * tasks[0].config.T

    def draws():
        for t, c in zip(tasks, counts):
            batch.camera.episode_draws(t.scenario.seed, c)

    def walkers():
        for t in tasks:
            t.scenario.walker.states(grid)

    def prepare(rollout, fill):
        states, inputs, params = (a.reshape(episodes, -1) for a in rollout.args)

        def go():
            batch._DRAWN.clear()  # new seeds
            for j, t in enumerate(tasks):
                states[j] = batch.initial_state(t, key[6])
                rollout.written[j] = fill(t, inputs[j].reshape(n, batch.INPUTS.size), rollout.written[j])
                params[j] = batch.parameters(t)
        return go

    prepare_before, prepare_now = prepare(g, fill_before), prepare(f, batch.fill_inputs)
    prepare_before()
    prepare_now()
    assert all(np.array_equal(a, b) for a, b in zip(g.args, f.args))
    f()
    g()
    final = f.res[0].reshape(episodes, -1).copy()
    assert np.array_equal(g.res[0].reshape(episodes, -1), final)  # the same numbers (== : a zero of either sign)

    def summary():
        for j, t in enumerate(tasks):
            batch.summarize(t, final[j])

    pairs = {"prepare inputs": [(best(prepare_before, 1), best(prepare_now, 1)) for _ in range(repeat)],
             "casadi evaluation": [(best(g, 1), best(f, 1)) for _ in range(repeat)]}
    per = {"prepare inputs, as it was": min(b for b, _ in pairs["prepare inputs"]),
           "prepare inputs, now": min(a for _, a in pairs["prepare inputs"]),
           "  the camera's draws": best(draws, repeat), "  the walker's states": best(walkers, repeat),
           "casadi evaluation": min(a for _, a in pairs["casadi evaluation"]),
           "casadi evaluation, as it was": min(b for b, _ in pairs["casadi evaluation"]),
           "summary (metrics)": best(summary, repeat)}
    ratios = {k: float(np.median([b / a for b, a in v])) for k, v in pairs.items()}
    return {k: 1e3 * v / episodes for k, v in per.items()}, ratios


class Recorded(dict):
    """Rates, with the 1-minute load average when each was measured (in ``loads``)."""

    def __setitem__(self, key, value):
        self.loads[key] = os.getloadavg()[0]
        super().__setitem__(key, value)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer episodes and repeats")
    args = parser.parse_args(argv)
    quick = args.quick
    compiled = build.compiler() is not None
    print(f"{DURATION:g} s episodes at 50 Hz, camera + EKF; C compiler: {build.compiler() or 'none'}; "
          f"cores: {batch.cpu_count()}; load average {os.getloadavg()[0]:.1f} (1 min)")
    for name, scenario in workloads().items():
        s = scenario.replace(seed=0)
        steps = len(simulation.simulate(s, sensing=s.sensing()).t)
        print(f"\n{name}: {steps} control steps (seed 0)")
        rates, loads = Recorded(), {}
        rates.loads = loads
        rates["python"] = python_rate(scenario, 4 if quick else 10, 1 if quick else 3)
        rates["batch, casadi VM"] = batch_rate(scenario, 128 if quick else 512, "vm", 1, 1 if quick else 3)
        if compiled:
            n, repeat = (512, 3) if quick else (2048, 5)
            # as it was and now, in pairs measured back to back, so that both see the same share of the
            # machine; the ratio is the median of the pairs' ratios
            paired = {}
            for processes, label in ((1, "batch, compiled"), (2, "batch, compiled, 2 processes")):
                now, before = [], []
                for _ in range(repeat):
                    now.append(batch_rate(scenario, processes * n, "compiled", processes, 1))
                    with engine_before():
                        before.append(batch_rate(scenario, processes * n, "compiled", processes, 1))
                rates[label] = max(now)
                rates["  the engine as it was" + label[len("batch, compiled"):]] = max(before)
                paired[processes] = float(np.median(np.divide(now, before)))
            if scenario.estimation.camera.latency == 0:
                rates["  same, as a sweep (20 seeds)"] = batch_rate(scenario, 2 * n, "compiled", 2, repeat, sweep=True)
        for label, rate in rates.items():
            ratio = rate / rates["python"]
            print(f"  {label:36s} {rate:9.1f} episodes/s   {ratio:7.1f} x python   (load {loads[label]:.1f})")
        if compiled:
            print(f"  now / as it was (median of {repeat} pairs measured back to back): {paired[1]:.2f}x in one "
                  f"process, {paired[2]:.2f}x in two")
        if compiled and scenario.estimation.camera.latency == 0:
            print("  compiled, per episode in one process (ms; ratio to the casadi evaluation):")
            parts, ratios = breakdown(scenario)
            for label, ms in parts.items():
                print(f"    {label:30s} {ms:7.3f} ms   {ms / parts['casadi evaluation']:5.2f}")
            before = (parts["prepare inputs, as it was"] + parts["casadi evaluation, as it was"]
                      + parts["summary (metrics)"])
            now = parts["prepare inputs, now"] + parts["casadi evaluation"] + parts["summary (metrics)"]
            print(f"    as it was / now (median of the pairs measured back to back): casadi evaluation "
                  f"{ratios['casadi evaluation']:.2f}x, inputs {ratios['prepare inputs']:.2f}x; "
                  f"these parts of an episode, best of each: {before / now:.2f}x; "
                  f"casadi's share now {parts['casadi evaluation'] / now:.0%}")
    print("\ngoal: >= 2000 episodes/s through the batch engine on 2 cores for new seeds")


if __name__ == "__main__":
    main()
