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
numpy (the camera's random numbers above all), the casadi evaluation, and the
summary (the metrics from the final state); the inputs as they were prepared
before (two numpy calls per frame for the draws, every column written per
episode) beside today's (numpy's generator functions called in C, one call per
episode: interception.simulation.draws; the schedule's columns written once per buffer),
in the same run.

The engine as it was beside today's, in the same run (the line "the engine as
it was" and the casadi evaluation "as it was", checked equal):
it evaluated the whole step at every step until the episode's end, and every
chunk; today a step without a frame, once the camera has locked on, is the
step reduced to the filter's predict (1066 instructions against 1964 for the
whole step; about seven steps in ten at 50 Hz with a 15 Hz camera), every
step within the episode drops the test of its end (1767 with a frame), and
the steps past the episode's last one and the chunks after its end are not
evaluated (``batch.chunk_function``). Compiler flags measured on the chunk (chase, in
one run): -O3, and -O2 with -fno-math-errno, were no faster than -O2 (0.82x),
-O1 slower (0.75x); build.FLAGS stays -O2.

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
    """The compiled chunk as it was: every step evaluates the whole step until the
    episode's end (a frame or not), the steps past its last one too."""
    step = batch.episode_step.step_function(*variant[:-1], controller=batch.interceptor_function(variant[-1]))
    layout = batch.episode_step.state_layout(variant[6])
    s, u, p = (ca.SX.sym(n, L.size) for n, L in (("s", layout), ("u", batch.INPUTS), ("p", batch.PARAMETERS)))
    name = step.name().replace("episode_step", "chunk_before")
    live = ca.Function(f"{name}_live", [s, u, p], [step(s, u, p)[0]], {"cse": True})
    skip = ca.Function.conditional(f"{name}_skip", [live], ca.Function(f"{name}_idle", [s, u, p], [s]))
    S, U, P = ca.MX.sym("s", layout.size), ca.MX.sym("u", batch.INPUTS.size), ca.MX.sym("p", batch.PARAMETERS.size)
    one = ca.Function(f"{name}_one", [S, U, P], skip.call([S[batch.STATE.slice("done")], S, U, P]))
    S0, UU = ca.MX.sym("state", layout.size), ca.MX.sym("inputs", batch.INPUTS.size, batch.CHUNK)
    out = one.mapaccum(batch.CHUNK).call([S0, UU, ca.repmat(P, 1, batch.CHUNK)])
    return build.compiled(ca.Function(name, [S0, UU, P], [out[0][:, -1]]), "compiled")


@functools.lru_cache(maxsize=16)
def rollout_before(variant, chunks, episodes, rows=False, engine="compiled"):
    """batch.rollout as it was: every chunk evaluated, on :func:`chunk_before`."""
    assert not rows and engine == "compiled"
    c = chunk_before(variant)
    S0, U, P = ca.MX.sym("s", batch.STATE.size), ca.MX.sym("u", batch.INPUTS.size, batch.CHUNK * chunks), \
        ca.MX.sym("p", batch.PARAMETERS.size)
    episode = ca.Function(f"episode_before_{chunks}", [S0, U, P], [c.mapaccum(chunks).call([S0, U, ca.repmat(P, 1, chunks)])[0][:, -1]])
    mapped = batch._Buffered(episode.map(episodes) if episodes > 1 else episode)
    mapped.written = [None] * episodes  # (one call evaluates every episode)
    return mapped


@contextlib.contextmanager
def engine_before():
    """batch.run on the rollout as it was, in this process."""
    now = batch.rollout
    batch.rollout = rollout_before
    try:
        yield
    finally:
        batch.rollout = now


def per_frame_draws(seed, frames):
    """The camera's draws as they were drawn before: numpy calls per frame."""
    return batch.camera.episode_draws(seed, frames, native=False)


def per_frame_fill(task, out):
    """The inputs as they were prepared before: every column written per episode, the draws per frame."""
    I = batch.INPUTS
    n = out.shape[0]
    T, last = task.config.T, batch.steps(task)
    t = np.arange(n) * T
    position, velocity = task.scenario.walker.states(t)
    out[:, I.slice("t")] = t[:, None]
    out[:, I.slice("person")] = position
    out[:, I.slice("person_velocity")] = velocity
    out[:, I.slice("live")] = (np.arange(n) <= last)[:, None]
    draws = out[:, I.slice("draws")]
    draws[:] = 0.0
    frames = batch.frame_steps(T, task.scenario.estimation.camera.rate, n).copy()
    frames[last + 1:] = False
    out[:, I.slice("frame")] = frames[:, None]
    drawn = per_frame_draws(task.scenario.seed, int(frames.sum()))
    draws[0] = drawn[0]
    draws[frames] = drawn[1:]
    out[:, I.slice("occluded")] = 0.0


def breakdown(scenario, episodes=batch.BATCH, repeat=5):
    """Per episode, ms, compiled, in one process, new seeds: preparing the inputs
    (before: numpy calls per frame; now: one C call), the camera's draws alone, the
    casadi evaluation, and the summary (the metrics from the final state)."""
    tasks = [batch._task((scenario.replace(seed=seed), None, False)) for seed in range(episodes)]
    key = batch.variant(tasks[0])
    chunks = -(-(batch.steps(tasks[0]) + 1) // batch.CHUNK)
    f = batch.rollout(key, chunks, episodes, False, "compiled")
    n = chunks * batch.CHUNK
    states, inputs, params = (a.reshape(episodes, -1) for a in f.args)
    counts = [int(batch.frame_steps(t.config.T, t.scenario.estimation.camera.rate, n)[:batch.steps(t) + 1].sum())
              for t in tasks]

    def draws_before():
        for t, c in zip(tasks, counts):
            per_frame_draws(t.scenario.seed, c)

    def draws_now():
        for t, c in zip(tasks, counts):
            batch.camera.episode_draws(t.scenario.seed, c)

    def prepare_before():
        for j, t in enumerate(tasks):
            states[j] = batch.initial_state(t)
            per_frame_fill(t, inputs[j].reshape(n, batch.INPUTS.size))
            params[j] = batch.parameters(t)

    def prepare_now():
        batch._DRAWN.clear()  # new seeds
        for j, t in enumerate(tasks):
            states[j] = batch.initial_state(t)
            f.written[j] = batch.fill_inputs(t, inputs[j].reshape(n, batch.INPUTS.size), f.written[j])
            params[j] = batch.parameters(t)

    prepare_now()
    f()
    final = f.res[0].reshape(episodes, batch.STATE.size).copy()
    g = rollout_before(key, chunks, episodes)
    for a, b in zip(g.args, f.args):
        a[:] = b
    g()
    assert np.array_equal(g.res[0].reshape(episodes, -1), final)  # the same numbers (== : a zero of either sign)

    def summary():
        for j, t in enumerate(tasks):
            batch.summarize(t, final[j])

    per = {"prepare inputs, before": best(prepare_before, repeat), "prepare inputs, now": best(prepare_now, repeat),
           "  the camera's draws, before": best(draws_before, repeat),
           "  the camera's draws, now": best(draws_now, repeat),
           "casadi evaluation": best(f, repeat), "casadi evaluation, as it was": best(g, repeat),
           "summary (metrics)": best(summary, repeat)}
    return {k: 1e3 * v / episodes for k, v in per.items()}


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
            n = 512 if quick else 2048
            rates["batch, compiled"] = batch_rate(scenario, n, "compiled", 1, 2 if quick else 3)
            if scenario.estimation.camera.latency == 0:
                with engine_before():
                    rates["  the engine as it was"] = batch_rate(scenario, n, "compiled", 1, 2 if quick else 3)
            rates["batch, compiled, 2 processes"] = batch_rate(scenario, 2 * n, "compiled", 2, 2 if quick else 3)
            if scenario.estimation.camera.latency == 0:
                rates["  same, as a sweep (20 seeds)"] = batch_rate(scenario, 2 * n, "compiled", 2,
                                                                    2 if quick else 3, sweep=True)
        for label, rate in rates.items():
            ratio = rate / rates["python"]
            print(f"  {label:32s} {rate:9.1f} episodes/s   {ratio:7.1f} x python   (load {loads[label]:.1f})")
        if compiled and scenario.estimation.camera.latency == 0:
            print("  compiled, per episode in one process (ms; ratio to the casadi evaluation):")
            parts = breakdown(scenario)
            for label, ms in parts.items():
                print(f"    {label:30s} {ms:7.3f} ms   {ms / parts['casadi evaluation']:5.2f}")
            before = parts["prepare inputs, before"] + parts["casadi evaluation"] + parts["summary (metrics)"]
            now = parts["prepare inputs, now"] + parts["casadi evaluation"] + parts["summary (metrics)"]
            print(f"    casadi evaluation, as it was / now: "
                  f"{parts['casadi evaluation, as it was'] / parts['casadi evaluation']:.2f}x; "
                  f"episode in one process, compiled, engine as it was / now: "
                  f"{rates['batch, compiled'] / rates['  the engine as it was']:.2f}x")
            print(f"    inputs before / now: {parts['prepare inputs, before'] / parts['prepare inputs, now']:.1f}x; "
                  f"episode before / now: {before / now:.2f}x; casadi's share now {parts['casadi evaluation'] / now:.0%}")
    print("\ngoal: >= 2000 episodes/s through the batch engine on 2 cores for new seeds")


if __name__ == "__main__":
    main()
