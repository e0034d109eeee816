"""The batch engine equals the single-episode Python path.

The reference is :func:`simulation.simulate` with the scenario's
:class:`CameraEKF` (or perfect sensing), run step by step in Python; the batch
engine runs the same episodes inside casadi, compiled, from the same seeds.
Both read the same random numbers (``camera.episode_draws`` is checked against
what the camera draws), so they agree to rounding: 1e-9 on every row and every
metric. Compilation happens once per session (and is cached on disk).
"""

import math
import time

import casadi as ca
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from interception.simulation import metrics
from interception.simulation import camera
from interception.simulation import simulation
from interception.simulation import scenarios
from interception.batch import episode_step
from interception.batch import batch
from interception import build
from interception.simulation.camera import Camera, CameraConfig
from interception.simulation.sensing import CameraEKF
from interception.control.controller import InterceptionController

from conftest import examples

TOLERANCE = 1e-9
ROW_FIELDS = ("t", "pose", "person", "person_velocity", "estimate", "command", "errors", "V", "distance", "track",
              "bearing", "saturation")
SCENARIOS = tuple(scenarios.SCENARIOS)


@pytest.fixture(scope="session")
def engine():
    """The compiled engine when a compiler works (built once, then loaded from the cache)."""
    return "compiled" if build.compiler() else "vm"


def reference(scenario, config=None, perfect=False):
    episode = simulation.simulate(scenario, config, sensing=scenario.sensing(perfect))
    return episode, metrics.failure(episode)


def assert_same_episode(got, want):
    assert len(got.t) == len(want.t), (len(got.t), len(want.t))
    for name in ROW_FIELDS:
        difference = np.max(np.abs(np.asarray(getattr(got, name)) - np.asarray(getattr(want, name))))
        assert difference <= TOLERANCE, (name, difference)
    assert (got.mode == want.mode).all()
    assert got.arrival_index == want.arrival_index


def assert_same_metrics(got, want, failure, tracked):
    assert set(want) <= set(got)
    for key, value in want.items():
        if isinstance(value, float) and not isinstance(value, bool):
            assert math.isclose(got[key], value, rel_tol=0, abs_tol=TOLERANCE), (key, got[key], value)
        else:
            assert got[key] == value, (key, got[key], value)
    assert got["failure"] == failure
    if tracked is None:
        assert got["tracked_fraction"] is None
    else:
        assert math.isclose(got["tracked_fraction"], tracked, abs_tol=1e-12)


@pytest.mark.parametrize("name", SCENARIOS)
def test_batch_equals_the_python_path_with_camera_and_ekf(name, engine):
    """Every named scenario, several seeds in one batch: every row and every metric."""
    seeds = (0, 1, 2) if name in ("straight", "stationary") else (5,)
    tasks = [(scenarios.get(name).replace(seed=seed), None, False) for seed in seeds]
    episodes = batch.run_batch(tasks, engine, rows=True)
    results = batch.run(tasks, engine)
    for (scenario, _, _), got, result in zip(tasks, episodes, results):
        want, failure = reference(scenario)
        assert_same_episode(got, want)
        assert_same_metrics(result, want.metrics, failure, want.sensing["tracked_fraction"])
        assert got.metrics == pytest.approx(want.metrics, abs=TOLERANCE)


@pytest.mark.parametrize("name", ["straight", "stationary", "circle"])
def test_batch_equals_the_python_path_with_perfect_sensing(name, engine):
    scenario = scenarios.get(name)
    [got] = batch.run_batch([(scenario, None, True)], engine, rows=True)
    [result] = batch.run([(scenario, None, True)], engine)
    want, failure = reference(scenario, perfect=True)
    assert_same_episode(got, want)
    assert_same_metrics(result, want.metrics, failure, None)


def test_one_batch_with_different_settings_per_episode(engine):
    """Gains, approach angle, horizon, goal, the paper's labels and prediction,
    the filter's models, noise and speeds in one call: each episode equals its
    own Python run (the parameters reach the right inputs)."""
    base = scenarios.get("straight")
    c, e = base.controller, base.estimation
    noisy = e.replace(camera=e.camera.replace(sigma_bearing=0.03, p_miss=0.3, p_outlier=0.1, fov=math.radians(45)))
    cases = [
        (base.replace(seed=11), c.replace(k1=0.8, k2=3.0, beta=0.4)),
        (base.replace(seed=12), c.replace(horizon_mode="fixed", horizon=30, goal="person")),
        (base.replace(seed=13), c.replace(predict=False, v_max=0.7, omega_max=1.0)),
        (base.replace(seed=14), c.replace(labels="paper", prediction="paper", horizon_mode="fixed")),
        (base.replace(seed=15, estimation=noisy).with_speed(1.4), c.replace(d_stop=1.3, beta=-0.3)),
        (base.replace(seed=16, estimation=e.replace(filter=e.filter.replace(process="paper", q=0.8))), c),
        (base.replace(seed=17, estimation=e.replace(filter=e.filter.replace(measurement="cartesian"))), c),
        (scenarios.get("sine-high").replace(seed=18, duration=15.0), c.replace(T=0.04)),
        # the continuous horizon and its out-of-reach heading (reach_width reaches its input)
        (scenarios.get("circle").replace(seed=19, duration=15.0), c.replace(horizon_mode="continuous", reach_width=0.05)),
        # the arrival onto the point (sight_radius reaches its input)
        (scenarios.get("sine-high").replace(seed=20, duration=12.0), c.replace(sight_radius=0.55)),
    ]
    tasks = [(s, config, False) for s, config in cases]
    results = batch.run(tasks, engine)
    for (scenario, config), result in zip(cases, results):
        want, failure = reference(scenario, config)
        assert_same_metrics(result, want.metrics, failure, want.sensing["tracked_fraction"])
    assert len({r["arrival_time_s"] for r in results}) > 4  # the settings did make a difference


def test_compiled_equals_the_virtual_machine(engine):
    if engine != "compiled":
        pytest.skip("no C compiler here: only the virtual machine runs")
    tasks = [(scenarios.get("sine-low").replace(seed=s), None, False) for s in range(4)]
    compiled, vm = batch.run(tasks, "compiled"), batch.run(tasks, "vm")
    for a, b in zip(compiled, vm):
        assert a == pytest.approx(b, abs=1e-12)


def test_worker_processes_give_the_same_results(engine, monkeypatch):
    monkeypatch.setattr(batch, "BATCH", 3)  # several batches, shared by the workers
    tasks = [(scenarios.get("straight").replace(seed=s, duration=12.0), None, False) for s in range(8)]
    assert batch.run(tasks, engine, processes=2) == batch.run(tasks, engine, processes=1)


def test_batches_share_a_function_and_a_length_and_results_keep_the_tasks_order(engine, monkeypatch):
    """Interleaved tasks of two compiled Functions and two lengths: each batch holds
    tasks of one Function and one length (at most BATCH), every task once, and the
    results, in the tasks' order, are those of each task run alone, in one process
    and in two (this one and a worker)."""
    monkeypatch.setattr(batch, "BATCH", 3)
    base = scenarios.get("straight").replace(duration=6.0)
    tasks = [batch._task((base.replace(seed=s, duration=6.0 if s % 4 < 2 else 9.0), None, s % 2 == 0))
             for s in range(14)]
    grouped, order = batch._batches(tasks)
    assert sorted(order) == list(range(len(tasks)))
    assert len({key for key, _ in grouped}) == 4
    for (key, chunks), members in grouped:
        assert 1 <= len(members) <= 3 and members == sorted(members)
        assert {batch.variant(tasks[i]) for i in members} == {key}
        assert {math.ceil((batch.steps(tasks[i]) + 1) / batch.CHUNK) for i in members} == {chunks}
    alone = [batch.run_batch([t], engine)[0] for t in tasks]
    assert batch.run(tasks, engine) == alone
    assert batch.run(tasks, engine, processes=2) == alone


# ---------------------------------------------------------------- camera latency
def _late(scenario, latency):
    return scenario.replace(estimation=scenario.estimation.replace(
        camera=scenario.estimation.camera.replace(latency=latency)))


def test_batch_equals_the_python_path_with_camera_latency(engine):
    """Late detections, which CameraEKF applies at their frame's step and then
    predicts again: delays of 1, 3 (a latency between steps), 5 and LAG steps,
    at two periods, with occlusions, misses and outliers, in one batch (one
    compiled Function): every row and every metric."""
    T = scenarios.get("straight").controller.T
    noisy = scenarios.get("straight").estimation.camera.replace(p_miss=0.3, p_outlier=0.1,
                                                                occlusions=((2.0, 2.6),))
    cases = [
        (_late(scenarios.get("straight").replace(seed=51), 0.1), None),
        (_late(scenarios.get("sine-high").replace(seed=52), 0.05), None),
        (_late(scenarios.get("circle").replace(seed=53), T), None),
        (_late(scenarios.get("straight").replace(seed=54), episode_step.LAG * T), None),
        (scenarios.get("straight").replace(seed=55, estimation=scenarios.get("straight").estimation.replace(
            camera=noisy.replace(latency=0.12))), None),
        (_late(scenarios.get("sine-low").replace(seed=56), 0.2), scenarios.get("sine-low").controller.replace(T=0.04)),
    ]
    tasks = [(scenario, config, False) for scenario, config in cases]
    assert {batch.variant(batch._task(t))[6] for t in tasks} == {"camera-ekf-latency"}
    lags = {batch.parameters(batch._task(t))[batch._LAG] for t in tasks}
    assert lags == {1, 3, 5, 6, episode_step.LAG}
    episodes = batch.run_batch(tasks, engine, rows=True)
    results = batch.run(tasks, engine)
    for (scenario, config), got, result in zip(cases, episodes, results):
        want, failure = reference(scenario, config)
        assert want.sensing["late"] == 0  # every detection replayed, none dropped
        assert_same_episode(got, want)
        assert_same_metrics(result, want.metrics, failure, want.sensing["tracked_fraction"])
    # the latency did make a difference to the estimate
    prompt = simulation.simulate(_late(cases[0][0], 0.0), sensing=_late(cases[0][0], 0.0).sensing())
    n = min(len(prompt.t), len(episodes[0].t))
    assert np.max(np.abs(prompt.estimate[:n] - episodes[0].estimate[:n])) > 0.01


# ---------------------------------------------------------------- the shared random numbers
def test_a_step_with_latency_at_which_no_detection_arrives_is_the_full_steps_at_a_fraction_of_its_cost():
    """The batch engine's step with latency at which no detection arrives (once
    acquired) predicts the current filter once instead of recomputing it over
    the ring: along an episode with misses and outliers (lags 3 and 5), at every
    such step, the same next state and row as the full step to 1e-12, in
    under half its instructions."""
    variant_steps = {}
    for latency, seed in ((0.05, 61), (0.1, 62)):
        s = _late(scenarios.get("sine-high").replace(seed=seed), latency)
        s = s.replace(estimation=s.estimation.replace(camera=s.estimation.camera.replace(p_miss=0.2,
                                                                                         p_outlier=0.1)))
        task = batch._task((s, None, False))
        key = batch.variant(task)
        if key not in variant_steps:
            variant_steps[key] = (episode_step.step_function(*key[:-1]),
                                  episode_step.step_function(*key[:-1], quiet=True))
        full, quiet = variant_steps[key]
        n = batch.steps(task) + 1
        inputs = np.zeros((n, episode_step.INPUTS.size))
        batch.fill_inputs(task, inputs)
        p = batch.parameters(task)
        lag = int(p[batch._LAG])
        state = batch.initial_state(task, key[6])
        compared = arrivals = 0
        for k in range(n):
            nxt, row = (a.full().ravel() for a in full(state, inputs[k], p))
            if state[episode_step.LATE_STATE.slice("acquired")][0] == 1:
                if float(episode_step.arriving_detection(state, lag)) == 0:
                    q_nxt, q_row = (a.full().ravel() for a in quiet(state, inputs[k], p))
                    assert np.max(np.abs(q_nxt - nxt)) <= 1e-12 and np.max(np.abs(q_row - row)) <= 1e-12, k
                    compared += 1
                else:
                    arrivals += 1
            state = nxt
            if state[episode_step.STATE.slice("done")][0]:
                break
        assert compared > 100 and arrivals > 30
    assert quiet.n_instructions() < full.n_instructions() / 2


@pytest.mark.parametrize("latency", [0.0, 0.1])
def test_every_step_the_chunk_selects_is_the_full_step(latency):
    """Along an episode with misses and outliers, at every step the Function the
    chunk selects (the lock-on; without latency the step without a frame or with
    one; with latency the step at which no detection arrives or at which one
    does, whose ring's predicts run only where used) gives the full step's
    next state and row to 1e-12; and every branch is selected."""
    s = scenarios.get("sine-high").replace(seed=63)
    s = s.replace(estimation=s.estimation.replace(camera=s.estimation.camera.replace(p_miss=0.2, p_outlier=0.1,
                                                                                     latency=latency)))
    task = batch._task((s, None, False))
    key = batch.variant(task)
    full = episode_step.step_function(*key[:-1])
    select, index = batch.step_selection(key, rows=True)
    n = batch.steps(task) + 1
    inputs = np.zeros((n, episode_step.INPUTS.size))
    batch.fill_inputs(task, inputs)
    p = batch.parameters(task)
    state = batch.initial_state(task, key[6])
    selected = []
    for k in range(n):
        nxt, row = (a.full().ravel() for a in full(state, inputs[k], p))
        i = int(index(state, inputs[k], p))
        got, got_row = (a.full().ravel() for a in select(i, state, inputs[k], p))
        assert np.max(np.abs(got - nxt)) <= 1e-12 and np.max(np.abs(got_row - row)) <= 1e-12, (k, i)
        selected.append(i)
        state = nxt
        if state[episode_step.STATE.slice("done")][0]:
            break
    assert selected[0] == 0 and set(selected[1:]) == {1, 2}


def test_a_step_with_latency_at_which_a_detection_arrives_runs_only_the_predicts_it_uses():
    """The parts of the step with latency at which a detection arrives (the filter
    at the frame's step, one predict over a command of the ring, the rest of the
    step) add up to the step with all LAG - 2 of the ring's predicts, less their
    folding; with a lag of 5 steps (4 predicts) they take under three fifths of
    its instructions (each with its common subexpressions evaluated once)."""
    key = batch.variant(batch._task((_late(scenarios.get("straight"), 0.1), None, False)))
    late, coast = episode_step.arrival_parts(*key[4:6])
    rest, whole = (episode_step.step_function(*key[:-1], replayed=replayed) for replayed in (True, False))
    rest, whole = (ca.Function(f.name(), f.sx_in(), f.call(f.sx_in()), {"cse": True}) for f in (rest, whole))
    parts = late.n_instructions() + rest.n_instructions()
    assert parts + (episode_step.LAG - 2) * coast.n_instructions() >= 0.9 * whole.n_instructions()
    assert parts + 4 * coast.n_instructions() < 0.6 * whole.n_instructions()


def test_episode_draws_are_the_numbers_the_camera_draws(monkeypatch):
    """Record every draw the camera takes in a closed-loop episode: they are the
    rows of ``episode_draws`` for the same seed, in order."""
    taken = []
    for name in ("lock_on_draws", "frame_draws"):
        original = getattr(camera, name)

        def record(rng, original=original):
            u = original(rng)
            taken.append(np.array(u))
            return u
        monkeypatch.setattr(camera, name, record)
    scenario = scenarios.get("sine-high").replace(seed=21)
    simulation.simulate(scenario, sensing=CameraEKF(scenario.estimation))
    monkeypatch.undo()
    drawn = camera.episode_draws(21, len(taken) - 1)
    assert len(taken) > 100
    assert np.array_equal(np.array(taken), drawn)


def test_episode_draws_are_numpys_stream_in_the_cameras_order():
    """Independently of the camera's functions: the lock-on's six normals, then
    per frame two uniforms, two normals, two uniforms, from one Generator."""
    rng = np.random.default_rng(33)
    want = [rng.standard_normal(6)] + [np.concatenate([rng.random(2), rng.standard_normal(2), rng.random(2)])
                                       for _ in range(50)]
    assert np.array_equal(camera.episode_draws(33, 50), np.array(want))


def test_draws_of_fewer_frames_are_the_first_rows_of_more():
    """What lets the engine keep one array of draws per seed for a whole sweep."""
    long = camera.episode_draws(8, 400)
    for frames in (0, 1, 57, 400):
        assert np.array_equal(camera.episode_draws(8, frames), long[:frames + 1])
        assert np.array_equal(batch._draws(8, frames), long[:frames + 1])


def test_frame_schedule_is_the_cameras():
    for T, rate in ((0.02, 15.0), (0.04, 15.0), (0.02, 50.0), (0.05, 7.0), (0.01, 30.0)):
        cam = Camera(CameraConfig(rate=rate), seed=0)
        cam.acquire(0.0, (0.0, 0.0, 0.0), (5.0, 0.0), (0.0, 0.0))
        frames = [False]
        for k in range(1, 400):
            before = cam.counts["frames"]
            cam.capture(k * T, (0.0, 0.0, 0.0), (5.0, 0.0), (0.0, 0.0))
            frames.append(cam.counts["frames"] > before)
        assert np.array_equal(batch.frame_steps(T, rate, 400), frames), (T, rate)


# ---------------------------------------------------------------- refusals
def test_latency_beyond_the_ring_is_refused_with_a_reason():
    s = scenarios.get("straight")
    T = s.controller.T

    def late(latency):
        return s.replace(estimation=s.estimation.replace(camera=s.estimation.camera.replace(latency=latency)))
    with pytest.raises(ValueError, match=f"latency must be at most {episode_step.LAG} control steps"):
        batch.run([(late((episode_step.LAG + 0.5) * T), None, False)], "vm")
    # 5 T + 1e-9 s: the camera's test (frame + latency <= t + 1e-9) passes after 5 or 6 steps by rounding
    with pytest.raises(ValueError, match="latency must not lie within rounding"):
        batch.run([(late(0.1 + 1e-9), None, False)], "vm")
    batch.run([(late(10 * episode_step.LAG * T), None, True)], "vm")  # no camera, no latency


def test_a_person_the_camera_cannot_see_is_refused_as_by_the_camera():
    s = scenarios.get("stationary")
    far = s.replace(walker=s.walker.__class__(position=(30.0, 0.0)))
    with pytest.raises(ValueError, match="within 0.5 to 15 m"):
        simulation.simulate(far, sensing=far.sensing())
    with pytest.raises(ValueError, match="within 0.5 to 15 m"):
        batch.run([(far, None, False)], "vm")


# ---------------------------------------------------------------- the build cache
def test_build_cache_is_keyed_by_the_source(tmp_path, monkeypatch):
    import casadi as ca

    if build.compiler() is None:
        pytest.skip("no C compiler here")
    monkeypatch.setenv("INTERCEPTION_CACHE", str(tmp_path))
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [2 * x + 1])
    path = build.library(f)
    assert path.parent == tmp_path and path.exists()
    assert build.library(f) == path  # cached
    g = ca.Function("f", [x], [3 * x + 1])  # same name, another definition
    assert build.library(g) != path
    assert float(build.compiled(g, "compiled")(2.0)) == 7.0


def test_concurrent_builders_compile_a_library_once(tmp_path, monkeypatch):
    """Workers that need the same library at the same time (xdist's, a sweep's) share one compile."""
    import subprocess

    import casadi as ca

    from interception.parallel import parallel_map

    if build.compiler() is None:
        pytest.skip("no C compiler here")
    monkeypatch.setenv("INTERCEPTION_CACHE", str(tmp_path))
    log, run = tmp_path / "compiles.log", subprocess.run

    def slow_compile(command, *args, **kwargs):  # long enough that both workers ask before either is done
        if "-shared" in command:
            with open(log, "a") as f:
                f.write(f"{command[-3]}\n")
            time.sleep(1.0)
        return run(command, *args, **kwargs)

    monkeypatch.setattr(build.subprocess, "run", slow_compile)
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [5 * x - 1])
    paths = parallel_map(lambda _: build.library(f), range(2), 2)
    assert paths[0] == paths[1] and paths[0].exists()
    assert len(log.read_text().splitlines()) == 1
    assert float(build.compiled(f, "compiled")(2.0)) == 9.0


def test_without_a_compiler_the_virtual_machine_runs(monkeypatch):
    import casadi as ca

    monkeypatch.setattr(build, "compiler", lambda: None)
    x = ca.SX.sym("x")
    f = ca.Function("f", [x], [2 * x])
    assert build.compiled(f, "auto") is f
    with pytest.raises(ValueError, match="needs a working C compiler"):
        build.compiled(f, "compiled")
    with pytest.raises(ValueError, match="engine must be one of"):
        build.compiled(f, "gpu")


# ---------------------------------------------------------------- the draws in C
def test_draws_in_c_are_numpys_bit_for_bit():
    """camera.episode_draws through the C library (numpy's own generator functions on
    the episode's Generator) equals the numpy calls, for many seeds and lengths."""
    from interception.simulation import draws

    if draws.native() is None:
        pytest.skip("no C compiler or no numpy random library here")
    for seed in (*range(60), 2**40 + 7):
        for frames in (0, 1, 2, 57, 301):
            got = camera.episode_draws(seed, frames)
            assert np.array_equal(got, camera.episode_draws(seed, frames, native=False)), (seed, frames)


@settings(max_examples=60, deadline=None)
@given(seed=st.one_of(st.integers(0, 2**64 - 1), st.integers(0, 2**200)), frames=st.integers(0, 40))
def test_generator_made_in_c_is_numpys_default_rng(seed, frames):
    """The seed's Generator made in C (SeedSequence and PCG64) gives the numbers of
    numpy's default_rng(seed) on the same C draws, bit for bit, for any whole number
    seed (one word, two, many)."""
    from interception.simulation import draws

    if draws.native() is None:
        pytest.skip("no C compiler or no numpy random library here")
    got, want = np.empty((frames + 1, 6)), np.empty((frames + 1, 6))
    assert draws.seeded_draws(seed, frames, got)
    assert draws.episode_draws(np.random.default_rng(seed), frames, want)
    assert np.array_equal(got, want)


def test_generator_made_in_c_at_the_edges_of_the_words():
    """Seeds at the ends of one and two 32-bit words, numpy integers, and the seeds
    it leaves to numpy (None, bool, a SeedSequence, negative: numpy's own error)."""
    from interception.simulation import draws

    if draws.native() is None:
        pytest.skip("no C compiler or no numpy random library here")
    for seed in (0, 1, 2**32 - 1, 2**32, 2**64 - 1, 2**64, 2**96, np.int64(5), np.uint64(2**64 - 1), np.uint32(7)):
        got, want = np.empty((301, 6)), np.empty((301, 6))
        assert draws.seeded_draws(seed, 300, got), seed
        draws.episode_draws(np.random.default_rng(seed), 300, want)
        assert np.array_equal(got, want), seed
        assert np.array_equal(camera.episode_draws(seed, 300), want), seed
    for seed in (None, True, np.random.SeedSequence(3), -1, 2.0):
        assert not draws.seeded_draws(seed, 3, np.empty((4, 6))), seed
    with pytest.raises(ValueError):
        camera.episode_draws(-1, 3)


def test_draws_without_the_c_library_are_the_numpy_calls(monkeypatch):
    from interception.simulation import draws

    monkeypatch.setattr(draws, "native", lambda: None)
    assert not draws.episode_draws(np.random.default_rng(1), 3, np.empty((4, 6)))
    rng = np.random.default_rng(9)
    want = [rng.standard_normal(6)] + [np.concatenate([rng.random(2), rng.standard_normal(2), rng.random(2)])
                                       for _ in range(20)]
    assert np.array_equal(camera.episode_draws(9, 20), np.array(want))


def test_inputs_written_over_an_earlier_batch_are_the_episodes_own(engine):
    """The buffers keep the schedule's columns from one batch to the next: a batch
    after another with the same schedule (other seeds, another walker, occlusions,
    perfect sensing in a slot that had the camera) equals its own Python runs."""
    base = scenarios.get("straight").replace(duration=8.0)
    cam = base.estimation.camera
    occluded = base.estimation.replace(camera=cam.replace(occlusions=((1.0, 1.5),)))
    first = [(base.replace(seed=s), None, False) for s in (40, 41, 42)]
    then = [(base.replace(seed=43).with_speed(1.3), None, False), (base.replace(seed=44), None, True),
            (base.replace(seed=45, estimation=occluded), None, False)]
    batch.run_batch(first, engine)
    for (scenario, _, perfect), got in zip(then, batch.run_batch(then, engine)):
        want, failure = reference(scenario, perfect=perfect)
        assert_same_metrics(got, want.metrics, failure, None if perfect else want.sensing["tracked_fraction"])


def test_a_walkers_states_are_computed_once_for_its_episodes_and_kept_by_identity(engine, monkeypatch):
    """The walker's state on the grid is computed once for a batch of its episodes
    (other seeds); a walker equal to it as a value, but with a heading of -0.0
    (a velocity of -0.0 across, which atan2 reads), written over it in the same
    buffers, gets its own states, to the sign of each zero."""
    from interception.people.walkers import StraightWalker

    calls = []
    states = StraightWalker.states
    monkeypatch.setattr(StraightWalker, "states", lambda self, t: calls.append(self) or states(self, t))
    plus = StraightWalker(start=(8.0, 0.5), heading=0.0, speed=1.2)
    minus = StraightWalker(start=(8.0, 0.5), heading=-0.0, speed=1.2)
    assert plus == minus and np.signbit(minus.states([1.0])[1][0, 1]) != np.signbit(plus.states([1.0])[1][0, 1])
    calls.clear()
    base = scenarios.get("straight").replace(duration=6.0)
    tasks = [batch._task((base.replace(walker=plus, seed=s), None, False)) for s in range(70, 76)]
    key = batch.variant(tasks[0])
    chunks = math.ceil((batch.steps(tasks[0]) + 1) / batch.CHUNK)
    f = batch.rollout(key, chunks, len(tasks), False, engine)
    n = chunks * batch.CHUNK
    inputs = f.args[1].reshape(len(tasks), n, batch.INPUTS.size)
    batch._WALKED.clear()
    for j, task in enumerate(tasks):
        f.written[j] = batch.fill_inputs(task, inputs[j], f.written[j])
    assert calls == [plus]
    later = batch._task((base.replace(walker=minus, seed=80), None, False))
    f.written[0] = batch.fill_inputs(later, inputs[0], f.written[0])
    position, velocity = states(minus, np.arange(n) * later.config.T)
    for name, want in (("person", position), ("person_velocity", velocity)):
        got = inputs[0][:, batch.INPUTS.slice(name)]
        assert np.array_equal(got, want) and np.array_equal(np.signbit(got), np.signbit(want))
    assert calls == [plus, minus]


@settings(max_examples=examples(40), deadline=None)
@given(st.floats(5.0, 60.0), st.sampled_from([0.0, 0.03, 0.1]), st.floats(0.3, 2.0), st.floats(0.0, 3.0),
       st.floats(0.5, 3.0), st.floats(0.5, math.pi), st.floats(0.0, 0.5), st.booleans())
def test_the_engine_narrows_the_controller_to_the_camera_as_simulate_does(rate, latency, fov, pan_limit, omega_max,
                                                                        view_limit, unseen_after, perfect):
    """batch.parameters' view_limit and unseen_after are those of the configuration
    simulate runs (simulation.fitted_to_sensing, camera.fitted_controller), and the
    other controller parameters are the configuration's own."""
    s = scenarios.get("straight")
    cam = s.estimation.camera.replace(rate=rate, latency=latency, fov=fov, pan_limit=pan_limit)
    config = s.controller.replace(omega_max=omega_max, view_limit=view_limit, unseen_after=unseen_after)
    if camera.view_limit(cam, omega_max) <= 0:  # a camera no controller can keep the person in: refused alike
        with pytest.raises(ValueError, match="view_limit"):
            camera.fitted_controller(config, cam)
        return
    s = s.replace(estimation=s.estimation.replace(camera=cam), controller=config)
    sensing = s.sensing(perfect)
    fitted = simulation.fitted_to_sensing(config, sensing)
    assert fitted == (config if perfect else camera.fitted_controller(config, cam))
    p = batch.parameters(batch._task((s, config, perfect)))
    names = episode_step._policy.PARAMETERS
    got = dict(zip(names, p[:len(names)]))
    want = dict(zip(names, InterceptionController(fitted).parameters))
    assert got == want
    if not perfect:
        assert got["view_limit"] == min(view_limit, camera.view_limit(cam, omega_max))
        assert got["unseen_after"] == min(unseen_after, 1.0 / rate + latency)
