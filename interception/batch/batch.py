"""The batch engine: many closed-loop episodes evaluated inside casadi.

One episode is the step of :mod:`~interception.batch.episode_step` rolled out over time
(in chunks of ``CHUNK`` steps, written out one after the other, and the chunks by
``mapaccum``; the steps after the episode's end are skipped by a casadi
conditional, and the steps without a frame are reduced to the filter's predict:
:func:`chunk_function`), and a batch is that rollout over many episodes. The chunk is compiled to C when a compiler is present
(:mod:`~interception.build`, cached by the hash of its source); episodes are split into
batches that run in worker processes for the other cores.

What casadi gets per episode, prepared here in numpy: the walker's state on
the time grid (``walker.states``), the camera's frame schedule (the camera's
own float arithmetic: a frame when t >= next - 1e-9, next += 1 / rate) and the
episode's random numbers drawn up front from its seed
(:func:`~interception.simulation.camera.episode_draws`, the numbers :class:`~interception.simulation.camera.Camera` draws), and
the scenario's parameters (with a camera's latency, the delay in control
steps: :func:`latency_steps`). The result equals :func:`~interception.simulation.simulation.simulate` with
the scenario's :class:`~interception.simulation.sensing.CameraEKF` (or perfect sensing) to rounding:
the tests hold it to 1e-9. The sensing's model of the person (``EstimationConfig.model``)
is the constant-velocity EKF (``cv``) or the tracked IMM (``imm``, and ``ct``, the
turning walker's EKF alone: :mod:`~interception.batch.imm_step`).

Usage::

    results = batch.run([(scenario, config, perfect), ...], processes=2)

Each result is the episode's metrics (:func:`~interception.simulation.metrics.summarize`'s keys) with
``failure`` (:func:`~interception.simulation.metrics.failure`), ``seed`` and ``tracked_fraction``, as
:func:`~interception.comparison.experiments.run_episode` returns them.
"""

import collections
import functools
import math
import os
from typing import NamedTuple

import casadi as ca
import numpy as np

from interception.simulation import metrics
from interception.estimation import imm
from interception.simulation import camera
from interception.simulation import simulation
from interception.batch import episode_step
from interception import build
from interception.control import policy as _policy
from interception.control.controller import InterceptionController
from interception.batch.episode_step import INPUTS, PARAMETERS, ROW, STATE
from interception.parallel import parallel_map

#: Steps per compiled chunk of a rollout (2 s at 50 Hz): one compiled Function
#: serves every episode length, padded to whole chunks.
CHUNK = 100
#: Steps written out one after the other within a chunk (the blocks rolled out by
#: ``mapaccum``): the state is copied once a block, and the C source stays short.
BLOCK = 10
assert CHUNK % BLOCK == 0
#: Episodes per casadi call (and per task of a worker process).
BATCH = 64
#: The step's sensing of each model of the person's motion (``EstimationConfig.model``);
#: the models "imm" and "ct" share one Function (imm_step: the parameter turn_only).
SENSING_OF_MODEL = {"cv": "camera-ekf", "ct": "camera-imm", "imm": "camera-imm", "imm3": "camera-imm3"}
#: How long to try to reach a Dask scheduler.
DASK_TIMEOUT = "10s"
#: Keep the worker processes of :func:`run` from one run to the next (``parallel_map``'s
#: ``keep``: the batches are pickled to them; ``interception.parallel.shutdown`` ends them),
#: rather than fork them for every run.
KEEP_WORKERS = True


class Task(NamedTuple):
    """One episode: a scenario, optionally another controller, and the sensing."""

    scenario: object
    config: object = None  #: ControllerConfig; the scenario's by default
    perfect: bool = False  #: the true state instead of the camera + EKF
    #: A closed-form interceptor by name (``interception.interceptors.NAMES``, all but the MPC):
    #: the episode of ``simulate(scenario, config, sensing, controller=interceptors.controller(name,
    #: simulation.fitted_to_sensing(config, sensing)))``, with ``config`` as that interceptor sets it
    #: up; None: the policy of ``config``.
    interceptor: str = None


def _task(task):
    task = Task(*task) if isinstance(task, tuple) and not isinstance(task, Task) else task
    if not isinstance(task, Task):
        task = Task(task)
    config = task.config or task.scenario.controller
    if task.interceptor is not None:
        config = _interceptor(task.interceptor).configure(config)
    return task._replace(config=config)


def _interceptor(name):
    from interception import interceptors

    spec = interceptors.get(name)
    if spec.function is None:
        raise ValueError(f"interceptor {name!r} is not a casadi Function and cannot run on the batch engine "
                         f"(use simulation.simulate with its controller); the batch engine runs: "
                         f"{', '.join(n for n in interceptors.NAMES if interceptors.get(n).function is not None)}")
    return spec


def interceptor_function(name):
    """The casadi Function the step calls for interceptor ``name``: None for the
    policy's own (ours, the paper's design: the policy of the task's config,
    which the interceptor wraps unchanged), else the interceptor's."""
    if name is None:
        return None
    spec = _interceptor(name)
    return None if spec.policy else spec.function()


def variant(task):
    """The structural choices of an episode, which select the compiled Function;
    the last is the interceptor (None: the policy)."""
    c, e = task.config, task.scenario.estimation
    f = e.filter_config()
    name = task.interceptor if interceptor_function(task.interceptor) is not None else None
    sensing = "perfect" if task.perfect else SENSING_OF_MODEL[e.model]
    if not task.perfect and e.camera.latency != 0 and latency_steps(c.T, e.camera.latency, steps(task)) > 0:
        if sensing in ("camera-imm", "camera-imm3"):
            raise ValueError(f"camera latency must be 0 for the batch engine with the sensing model {e.model!r} "
                             f"(it replays late detections through the constant-velocity EKF only), got "
                             f"{e.camera.latency!r} s; run the episode with simulation.simulate")
        sensing = "camera-ekf-latency"
    return (c.labels, c.policy_prediction, c.goal, c.horizon_mode, f.process, f.measurement, sensing, name)


@functools.lru_cache(maxsize=256)
def latency_steps(T, latency, n):
    """The control steps from a frame to the step at which its detection reaches
    the filter (the camera's test, frame time + latency <= t + 1e-9, on simulate's
    times k T), for the frames of an episode of ``n`` steps: 0 without latency,
    at most ``episode_step.LAG``.

    Raises
    ------
    ValueError
        A latency of more than LAG steps, or one so close to a whole number of
        steps that rounding gives its frames different delays."""
    if latency == 0:
        return 0
    lag_max = episode_step.LAG
    t = np.arange(n + lag_max + 2) * T
    k = np.arange(1, n + 1)
    lags = np.full(n, -1)
    for d in range(lag_max + 1, -1, -1):  # the smallest delay that passes the test
        lags[t[k] + latency <= t[k + d] + 1e-9] = d
    if lags.min() < 0 or lags.max() > lag_max:
        raise ValueError(f"camera latency must be at most {lag_max} control steps ({lag_max * T:g} s at "
                         f"T = {T:g} s) for the batch engine, got {latency!r} s; run the episode with "
                         f"simulation.simulate")
    if lags.min() != lags.max():
        raise ValueError(f"camera latency must not lie within rounding of a whole number of control steps "
                         f"for the batch engine (its frames would reach the filter after {lags.min()} or "
                         f"{lags.max()} steps of T = {T:g} s), got {latency!r} s; change it by more than 1e-9 s")
    return int(lags[0])


def _variants(tasks):
    """variant of each task, computed once per (controller, estimation, sensing) object."""
    seen = {}
    out = []
    for t in tasks:
        k = (id(t.config), id(t.scenario.estimation), t.perfect)
        if k not in seen:
            seen[k] = variant(t)
        out.append(seen[k])
    return out


def steps(task):
    """The episode's number of control steps: simulate's round(duration / T)."""
    return int(round(task.scenario.duration / task.config.T))


# ---------------------------------------------------------------- inputs
@functools.lru_cache(maxsize=32)
def frame_steps(T, rate, n):
    """Whether the camera takes a frame at step k (k < n), after the lock-on at
    step 0: the camera's schedule, with its float arithmetic."""
    flags = np.zeros(n, bool)
    due = 0.0 + 1.0 / rate  # Camera.acquire at t = 0
    for k in range(1, n):
        t = k * T
        if t >= due - 1e-9:  # Camera.capture
            due += 1.0 / rate
            flags[k] = True
    flags.setflags(write=False)
    return flags


def parameters(task):
    """The episode's ``PARAMETERS`` vector: the controller's fitted to the camera
    (:func:`~interception.simulation.camera.fitted_controller`, as simulate does), and the lag."""
    e = task.scenario.estimation
    p = _parameters(task.config, e, tuple(task.scenario.robot_start[:2]), task.perfect)
    if task.perfect or e.camera.latency == 0:
        return p
    p = p.copy()
    p[_LAG] = latency_steps(task.config.T, e.camera.latency, steps(task))
    return p


@functools.lru_cache(maxsize=4096)
def _parameters(c, e, start_xy, perfect):
    cam, f = e.camera, e.filter_config()
    if not perfect:
        c = camera.fitted_controller(c, cam)
    p = dict(zip(_policy.PARAMETERS, InterceptionController(c).parameters))
    p.update({n: getattr(cam, n) for n in episode_step.CAMERA})
    p.update(q=f.q, gate=f.gate, sigma_velocity0=f.sigma_velocity0, reinit_after=f.reinit_after,
             max_rejections=f.max_rejections, filter_sigma_depth0=f.sigma_depth0,
             filter_depth_fraction=f.depth_fraction, filter_sigma_bearing=f.sigma_bearing,
             confirm_hits=f.confirm_hits, confirm_window=f.confirm_window, clutter=f.clutter,
             final_turn_timeout=simulation.FINAL_TURN_TIMEOUT, facing_tolerance=simulation.FACING_TOLERANCE,
             start_xy=start_xy, lag=0, **_imm_parameters(e))
    p = np.concatenate([np.atleast_1d(np.asarray(p[n], float)) for n in PARAMETERS.names])
    p.setflags(write=False)
    return p


def _imm_parameters(e):
    """The tracked IMM's parameters (``episode_step.IMM``) of the sensing ``e``: its
    ``imm.IMMConfig``, and turn_only for the model "ct"."""
    c = imm.IMMConfig(filter=e.filter_config())
    return dict(q_cv=c.q_cv, q_ct=c.q_ct, q_turn=c.q_turn, sojourn_cv=c.sojourn_cv, sojourn_ct=c.sojourn_ct,
                mu_ct=c.mu_ct, sigma_turn0=c.sigma_turn0, turn_only=float(e.model == "ct"),
                q_st=c.q_st, q_turn_st=c.q_turn_st, sojourn_st=c.sojourn_st, mu_st=c.mu_st)


def initial_state(task, sensing="camera-ekf"):
    """The episode's ``STATE`` (``episode_step.state_layout(sensing)``) at step 0: the
    robot at its start, nothing sensed yet. The filter's x and P are placeholders
    (finite), replaced at the lock-on."""
    s = _initial_state(sensing).copy()
    s[_ST["pose"]] = task.scenario.robot_start
    return s


@functools.cache
def _initial_state(sensing):
    layout = episode_step.state_layout(sensing)
    s = np.zeros(layout.size)
    for x, P in (("x", "P"), ("late_x", "late_P"))[:1 + (layout is episode_step.LATE_STATE)]:
        s[layout.slice(x)] = (0.0, 0.0, 1.0, 0.0)
        s[layout.slice(P)] = np.eye(4).ravel()
    s[STATE.slice("scan")] = 1.0
    s[STATE.slice("min_moving")] = np.inf
    if layout in (episode_step.IMM_STATE, episode_step.IMM3_STATE):
        n = layout.slice("imm_mu").stop - layout.slice("imm_mu").start
        s[layout.slice("imm_x")] = np.tile((0.0, 0.0, 1.0, 0.0, 0.0), n)
        s[layout.slice("imm_P")] = np.tile(np.eye(5).ravel(), n)
        s[layout.slice("imm_mu")] = 1 / n
    s.setflags(write=False)
    return s


_IN = {name: INPUTS.slice(name) for name in INPUTS.names}
_LAG = PARAMETERS.slice("lag").start
_ST = {name: STATE.slice(name) for name in STATE.names}


@functools.lru_cache(maxsize=256)
def _static_inputs(T, n, last, rate, occlusions):
    """The columns of an episode's inputs that depend only on its schedule: t (k * T,
    as simulate computes it), live (k <= last), the camera's frames (up to the
    last step; ``rate`` None: no camera) and occlusions; the others 0. Also the
    steps with a frame and how many."""
    out = np.zeros((n, INPUTS.size))
    t = np.arange(n) * T
    out[:, _IN["t"]] = t[:, None]
    out[:, _IN["live"]] = (np.arange(n) <= last)[:, None]
    frames = np.zeros(n, bool)
    if rate is not None:
        frames = frame_steps(T, rate, n).copy()
        frames[last + 1:] = False
        out[:, _IN["frame"]] = frames[:, None]
        if occlusions:
            out[:, _IN["occluded"]] = np.any([(a <= t) & (t < b) for a, b in occlusions], axis=0)[:, None]
    for a in (out, t, frames):
        a.setflags(write=False)
    return out, t, np.flatnonzero(frames), int(frames.sum())


def fill_inputs(task, out, written=None):
    """Write the episode's ``INPUTS``, one row per step, into ``out`` (n x INPUTS.size).

    The columns that depend only on the episode's schedule, and the walker's
    state, are written unless ``written``, the key returned by the previous
    call on the same ``out``, says they are there already (the same schedule;
    the same walker object). Returns that key.
    """
    n = out.shape[0]
    T, last = task.config.T, steps(task)
    cam = None if task.perfect else task.scenario.estimation.camera
    key = (T, n, last, None, ()) if cam is None else (T, n, last, cam.rate, cam.occlusions)
    static, t, frame_rows, count = _static_inputs(*key)
    walker = task.scenario.walker
    if written is None or written[0] != key:
        out[:] = static
        written = None
    if written is None or written[1] is not walker:
        out[:, _IN["person"]], out[:, _IN["person_velocity"]] = _walked(walker, T, t)
    if cam is not None:
        drawn = _draws(task.scenario.seed, count)
        draws = _IN["draws"]
        out[0, draws] = drawn[0]
        out[frame_rows, draws] = drawn[1:]
    return key, walker


_WALKED = collections.OrderedDict()
#: Walkers whose states on a time grid are kept (a sweep runs one walker in many episodes).
WALKERS_KEPT = 64


def _walked(walker, T, t):
    """``walker.states(t)``, (positions, velocities), kept per walker object and
    grid (read only). By identity, not equality: walkers equal as values may
    differ in the sign of a zero (a heading of -0.0), which atan2 reads; the
    entry holds the walker, so that its id is not another's."""
    key = (id(walker), T, t.size)
    have = _WALKED.get(key)
    if have is None or have[0] is not walker:
        have = _WALKED[key] = (walker, walker.states(t))
        while len(_WALKED) > WALKERS_KEPT:
            _WALKED.popitem(last=False)
    _WALKED.move_to_end(key)
    return have[1]


_DRAWN = collections.OrderedDict()
#: Seeds whose draws are kept (a sweep reuses its seeds for every combination).
DRAWS_KEPT = 4096


def _draws(seed, frames):
    """camera.episode_draws(seed, frames), kept per seed: the draws of fewer
    frames are the first rows of those of more (one stream, drawn in order)."""
    have = _DRAWN.get(seed)
    if have is None or have.shape[0] < frames + 1:
        have = camera.episode_draws(seed, frames)
        have.setflags(write=False)
        _DRAWN[seed] = have
        while len(_DRAWN) > DRAWS_KEPT:
            _DRAWN.popitem(last=False)
    _DRAWN.move_to_end(seed)
    return have[:frames + 1]


# ---------------------------------------------------------------- functions
@functools.cache
def chunk_function(variant, rows=False):
    """``CHUNK`` steps of one episode: ``(state, inputs[INPUTS x CHUNK],
    parameters) -> state`` (and the rows ``ROW x CHUNK`` with ``rows``).

    Each step evaluates one of four Functions (``Function.conditional``, which
    evaluates only the one selected): the step, for the lock-on at step 0;
    once the camera has locked on, at a step without a frame (most steps:
    50 Hz control, a 15 Hz camera), the step with ``frame`` 0 and ``acquired``
    1 fixed, which casadi reduces to the filter's predict (no detection, no
    update: about two fifths fewer instructions); at a step with a frame, the
    step with ``frame`` 1 and ``acquired`` 1 fixed (without the lock-on's
    part); and after the episode's end, or past its last step, none (the
    state as it is, rows of zeros, which ``episode`` drops as inactive: the
    step would leave the state unchanged and mark its row inactive). The
    steps are evaluated with ``done`` 0 and ``live`` 1 fixed, the values they
    are selected for, so that casadi drops the step's own test of them. Each
    is the step evaluated at the same values (a zero's sign aside, which
    casadi's folding of ``x + 0`` keeps).

    With camera latency the reduced steps are instead, once acquired, the
    step at which no detection arrives (``episode_step.arriving_detection``;
    about two steps in three at 15 Hz): the filter one predict on from the
    last step, where the step recomputes it from the filter at the frame's
    step with up to ``LAG`` predicts over the ring's commands (the same
    operations); and the step at which one arrives, with ``acquired`` 1 fixed.

    The steps are written out one after the other in blocks of ``BLOCK`` (and
    the blocks rolled out by ``mapaccum``), each selected Function writing the
    next state where the following one reads it: the state is copied once a
    block, where a ``mapaccum`` of single steps copies it out of each step and
    into the accumulated outputs.
    """
    select, index = step_selection(variant, rows)
    layout = episode_step.state_layout(variant[6])
    name = select.name().replace("_select", "")
    S0, P = ca.MX.sym("state", layout.size), ca.MX.sym("parameters", PARAMETERS.size)
    UU = ca.MX.sym("inputs", INPUTS.size, BLOCK)
    state, out_rows = S0, []
    for k in range(BLOCK):
        U = UU[:, k]
        out = select.call([index.call([state, U, P], True)[0], state, U, P])
        state = out[0]
        out_rows.extend(out[1:])
    block = ca.Function(f"{name}_block", [S0, UU, P], [state, ca.horzcat(*out_rows)] if rows else [state])
    UU = ca.MX.sym("inputs", INPUTS.size, CHUNK)
    out = block.mapaccum(CHUNK // BLOCK).call([S0, UU, ca.repmat(P, 1, CHUNK // BLOCK)])
    outputs = [out[0][:, -1], out[1]] if rows else [out[0][:, -1]]
    return ca.Function(name, [S0, UU, P], outputs, ["state", "inputs", "parameters"],
                       ["state_next", "rows"][:len(outputs)])


@functools.cache
def step_selection(variant, rows=False):
    """The Functions a step of :func:`chunk_function` selects from: ``(select,
    index)``, the ``Function.conditional`` ``(index, state, inputs, parameters)
    -> state_next`` (and the row with ``rows``) and the index of the Function
    that evaluates the step at ``(state, inputs, parameters)``."""
    controller = interceptor_function(variant[-1])
    step = episode_step.step_function(*variant[:-1], controller=controller)
    layout = episode_step.state_layout(variant[6])
    s, u, p = (ca.SX.sym(n, L.size) for n, L in (("s", layout), ("u", INPUTS), ("p", PARAMETERS)))
    name = step.name().replace("episode_step", "rows" if rows else "chunk")

    def stepped(state, inputs, label, function=step):
        state_next, row = function(state, inputs, p)
        return ca.Function(f"{name}_{label}", [s, u, p], [state_next, row] if rows else [state_next], {"cse": True})

    # all are evaluated only within the episode: done 0 and live 1, which drops the step's test of them
    s_on, u_on = _fixed(s, STATE.slice("done"), 0), _fixed(u, INPUTS.slice("live"), 1)
    s_acquired = _fixed(s_on, layout.slice("acquired"), 1)
    live = stepped(s_on, u_on, "live")
    latency = variant[6] == "camera-ekf-latency"
    if latency:
        # a step at which no detection arrives: one predict of the current filter, not the ring's
        quiet = episode_step.step_function(*variant[:-1], controller=controller, quiet=True)
        branches = [live, stepped(s_acquired, u_on, "quiet", quiet),
                    _arrival(variant, controller, name, rows, s, u, p, s_acquired, u_on)]
    else:
        branches = [live, stepped(s_acquired, _fixed(u_on, INPUTS.slice("frame"), 0), "coast"),
                    stepped(s_acquired, _fixed(u_on, INPUTS.slice("frame"), 1), "frame")]
    idle = ca.Function(f"{name}_idle", [s, u, p], [s, ca.DM.zeros(ROW.size)] if rows else [s])
    # 0: live, 1: coast or quiet, 2: frame or arrival, else idle
    select = ca.Function.conditional(f"{name}_select", branches, idle)

    # the index of the Function that evaluates the step at (S, U)
    S, U, P = ca.MX.sym("s", layout.size), ca.MX.sym("u", INPUTS.size), ca.MX.sym("p", PARAMETERS.size)
    ended = ca.logic_not(ca.logic_and(S[STATE.slice("done")] == 0, U[INPUTS.slice("live")] == 1))
    acquired = S[layout.slice("acquired")] == 1
    if latency:
        arrives = episode_step.arriving_detection(S, P[PARAMETERS.slice("lag")])
        reduced = ca.if_else(arrives == 0, 1, ca.if_else(arrives == 1, 2, 0))
    else:
        frame = U[INPUTS.slice("frame")]
        reduced = ca.if_else(frame == 0, 1, ca.if_else(frame == 1, 2, 0))
    index = ca.if_else(ended, len(branches), ca.if_else(acquired, reduced, 0))
    return select, ca.Function(f"{name}_index", [S, U, P], [index], ["state", "inputs", "parameters"], ["index"])


def _arrival(variant, controller, name, rows, s, u, p, s_acquired, u_on):
    """The step with latency at which a detection arrives, of an acquired filter
    (``s_acquired``, ``u_on``: its state and inputs with the values it is selected
    for fixed): the filter at the arriving frame's step, then each of the ring's
    predicts evaluated only where it is used (``Function.conditional``: up to lag
    - 1 of them, where the step evaluates ``LAG`` - 2 and selects), then the rest
    of the step (``episode_step.arrival_parts``)."""
    late_step, coast = episode_step.arrival_parts(*variant[4:6])
    rest = episode_step.step_function(*variant[:-1], controller=controller, replayed=True)
    late, acquired, current = (ca.SX.sym(n, k) for n, k in (("late", episode_step.REPLAYED.size), ("acquired", 1),
                                                               ("current", episode_step.REPLAYED.size)))
    after = ca.Function(f"{name}_arrival_rest", [s, u, p, late, acquired, current],
                        rest(s_acquired, u_on, p, late, acquired, current)[:2 if rows else 1], {"cse": True})
    f, command = ca.SX.sym("filter", episode_step.REPLAYED.size), ca.SX.sym("command", 2)
    replay = ca.Function.conditional(f"{name}_replay", [coast], ca.Function(f"{name}_kept", [f, command, p], [f]))
    S, U, P = ca.MX.sym("s", s.numel()), ca.MX.sym("u", u.numel()), ca.MX.sym("p", p.numel())
    late_x, late_acquired = late_step(S, P)
    filter_, commands = late_x, ca.reshape(S[episode_step.LATE_STATE.slice("ring_applied")], 2, episode_step.LAG)
    for i, use in episode_step.replay_uses(S[STATE.slice("rows")], P[PARAMETERS.slice("lag")]):
        filter_ = replay.call([ca.if_else(use, 0, 1), filter_, commands[:, i], P])[0]  # 0: predict, else kept
    return ca.Function(f"{name}_arrival", [S, U, P], after.call([S, U, P, late_x, late_acquired, filter_]))


def _fixed(x, block, value):
    """The symbols ``x`` with the entries of ``block`` (a slice) replaced by the constant ``value``."""
    entries = ca.vertsplit(x)
    for i in range(block.start, block.stop):
        entries[i] = value
    return ca.vertcat(*entries)


@functools.cache
def chunk(variant, rows=False, engine="auto"):
    """:func:`chunk_function`, compiled (or not: see :func:`~interception.build.compiled`)."""
    return build.compiled(chunk_function(variant, rows), engine)


@functools.lru_cache(maxsize=64)
def rollout(variant, chunks, episodes, rows=False, engine="auto"):
    """Whole episodes: ``chunks`` chunks (``mapaccum``) of each of ``episodes``
    episodes, one call an episode, through preallocated buffers (casadi's
    ``map`` over the episodes would be the same evaluations, and takes tens of
    milliseconds to build for each number of episodes)."""
    return _Buffered(episode_function(variant, chunks, rows, engine), episodes)


@functools.lru_cache(maxsize=64)
def episode_function(variant, chunks, rows=False, engine="auto"):
    """One episode of ``chunks`` chunks: ``(state, inputs, parameters) -> state``
    (and the rows with ``rows``), the chunks after the episode's end skipped."""
    c = chunk(variant, rows, engine)
    size = episode_step.state_layout(variant[6]).size
    # a chunk that starts after the episode's end is not evaluated (its steps would all be idle)
    s, u, p = ca.MX.sym("s", size), ca.MX.sym("u", INPUTS.size, CHUNK), ca.MX.sym("p", PARAMETERS.size)
    idle = ca.Function("idle", [s, u, p], [s, ca.MX.zeros(ROW.size, CHUNK)] if rows else [s])
    skip = ca.Function.conditional(f"{c.name()}_skip", [c], idle)  # index 0: the chunk, else idle
    once = ca.Function(f"{c.name()}_once", [s, u, p], skip.call([s[STATE.slice("done")], s, u, p]))
    S0, U, P = ca.MX.sym("s", size), ca.MX.sym("u", INPUTS.size, CHUNK * chunks), ca.MX.sym("p", PARAMETERS.size)
    out = once.mapaccum(chunks).call([S0, U, ca.repmat(P, 1, chunks)])
    outputs = [out[0][:, -1], out[1]] if rows else [out[0][:, -1]]
    return ca.Function(f"episode_{chunks}", [S0, U, P], outputs)


class _Buffered:
    """A casadi Function evaluated in place on numpy arrays (no conversion), for
    ``episodes`` sets of inputs side by side in ``args`` and of outputs in ``res``
    (each set contiguous, as casadi's ``map`` lays them out), one call a set
    through one buffer pointed at each set in turn."""

    def __init__(self, function, episodes=1):
        self.function = function
        n_in = [function.nnz_in(i) for i in range(function.n_in())]
        n_out = [function.nnz_out(i) for i in range(function.n_out())]
        self.args = [np.zeros(n * episodes) for n in n_in]
        self.res = [np.zeros(n * episodes) for n in n_out]
        self._buffer, self._evaluate = function.buffer()
        self._views = [([memoryview(a[j * n:(j + 1) * n]) for a, n in zip(self.args, n_in)],
                        [memoryview(r[j * n:(j + 1) * n]) for r, n in zip(self.res, n_out)])
                       for j in range(episodes)]
        #: per episode, the key of the schedule's inputs written (fill_inputs)
        self.written = [None] * episodes

    def __call__(self):
        buffer, evaluate = self._buffer, self._evaluate
        for args, res in self._views:
            for i, a in enumerate(args):
                buffer.set_arg(i, a)
            for i, r in enumerate(res):
                buffer.set_res(i, r)
            evaluate()


# ---------------------------------------------------------------- running
def run_batch(tasks, engine="auto", rows=False):
    """Run episodes in this process: results (see the module docstring), and
    with ``rows`` the :class:`~interception.simulation.simulation.Episode` of each instead."""
    tasks = [_task(t) for t in tasks]
    out = [None] * len(tasks)
    groups = {}
    for i, (task, key) in enumerate(zip(tasks, _variants(tasks))):
        groups.setdefault((key, math.ceil((steps(task) + 1) / CHUNK)), []).append(i)
    for (key, chunks), members in groups.items():
        for start in range(0, len(members), BATCH):
            part = members[start:start + BATCH]
            f = rollout(key, chunks, len(part), rows, engine)
            n = chunks * CHUNK
            states, inputs, params = (a.reshape(len(part), -1) for a in f.args)
            for j, i in enumerate(part):
                states[j] = initial_state(tasks[i], key[6])
                f.written[j] = fill_inputs(tasks[i], inputs[j].reshape(n, INPUTS.size), f.written[j])
                params[j] = parameters(tasks[i])
            f()
            final = f.res[0].reshape(len(part), -1)
            trajectory = f.res[1].reshape(len(part), n, ROW.size) if rows else None
            for j, i in enumerate(part):
                _check_acquired(tasks[i], final[j])
                out[i] = episode(tasks[i], trajectory[j]) if rows else summarize(tasks[i], final[j])
    return out


def run(tasks, engine="auto", processes=1, progress=False, label="episodes", scheduler=None):
    """Results of many episodes, in order, in batches of at most ``BATCH`` episodes
    that share a compiled Function and an episode length (``_batches``): in
    this process, in ``processes`` processes (this one and ``processes - 1``
    workers, ``interception.parallel.parallel_map`` with ``here``), or, with
    ``scheduler`` (the address of a Dask scheduler, or a ``dask.distributed``
    Client or cluster), on a Dask cluster: the same batches, each run by
    :func:`run_batch` on a worker. The worker processes are kept for the next
    run (``KEEP_WORKERS``)."""
    tasks = [_task(t) for t in tasks]
    grouped, order = _batches(tasks)
    for (key, _), _ in grouped:  # build (or load) before the workers start
        chunk(key, False, engine)
    batches = [[tasks[i] for i in members] for _, members in grouped]
    processes = max(1, min(int(processes), len(batches) or 1))
    client = own = None
    if scheduler is not None:  # connect first: a bad address fails before anything starts
        client, own = _dask_client(scheduler)
    if client is None:
        for (key, chunks), size in {(k, len(members)) for k, members in grouped}:  # here, once for all workers
            rollout(key, chunks, size, False, engine)
        results = parallel_map(functools.partial(run_batch, engine=engine), batches, processes, progress, label,
                               weight=len, here=True, keep=KEEP_WORKERS)
    else:
        bar = None
        if progress:
            from interception.progress import Bar
            bar = Bar(len(tasks), label)
        results = [None] * len(batches)
        try:
            _on_dask(client, batches, engine, results, bar)
        finally:
            if own:
                client.close()
            bar and bar.close()
    out = [None] * len(tasks)
    for i, result in zip(order, (r for part in results for r in part)):
        out[i] = result
    return out


def _batches(tasks):
    """The tasks in batches of at most ``BATCH`` that share a compiled Function and
    an episode length in chunks: ``[((variant, chunks), [task index, ...]), ...]``,
    and the task indices in the order of the batches."""
    groups = {}
    for i, (task, key) in enumerate(zip(tasks, _variants(tasks))):
        groups.setdefault((key, math.ceil((steps(task) + 1) / CHUNK)), []).append(i)
    batches = [(key, members[j:j + BATCH]) for key, members in groups.items() for j in range(0, len(members), BATCH)]
    return batches, [i for _, members in batches for i in members]


def _dask_client(scheduler):
    """(client, whether it is ours to close) for an address, a Client or a cluster."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise ValueError("scheduler: Dask is not installed; install it with: pip install 'interception[dask]'") \
            from None
    if isinstance(scheduler, Client):
        return scheduler, False
    try:
        return Client(scheduler, timeout=DASK_TIMEOUT), True
    except (OSError, TimeoutError, ValueError) as exc:
        raise ValueError(f"scheduler: cannot connect to {scheduler!r} ({exc})") from None


def _on_dask(client, batches, engine, results, bar):
    from dask.distributed import as_completed

    futures = client.map(run_batch, batches, engine=engine, pure=False)
    index = {f.key: b for b, f in enumerate(futures)}
    for future in as_completed(futures):
        b = index[future.key]
        results[b] = future.result()
        bar and bar.update(len(batches[b]))


def _check_acquired(task, final):
    if final[STATE.slice("invalid")][0]:
        # The reference raises at the lock-on; say why in its words.
        pose = task.scenario.robot_start
        position, velocity = task.scenario.walker.state(0.0)
        camera.Camera(task.scenario.estimation.camera, 0).acquire(0.0, pose, position, velocity)
        raise ValueError(f"{task.scenario.name}: the camera cannot acquire the person")


# ---------------------------------------------------------------- results
#: The blocks of the final state that the metrics read.
_SUMMARY = ("arrived", "t_arrival", "arrival_xy", "arrival_person", "arrival_velocity", "min_moving", "blind_rows",
            "unconfirmed_rows", "phantom_rows", "bearing", "min_distance", "path", "t_last", "rows", "lost_rows",
            "reachable", "meeting")


def summarize(task, final):
    """The metrics of an episode from its final state: :func:`~interception.simulation.metrics.outcome`
    and :func:`~interception.simulation.metrics.failure_reason` of the figures accumulated in the rollout."""
    s = {name: final[_ST[name]] for name in _SUMMARY}
    c = task.config
    arrived = bool(s["arrived"][0])
    arrival = (s["t_arrival"][0], s["arrival_xy"], s["arrival_person"], s["arrival_velocity"]) if arrived else None
    moving = s["min_moving"][0]
    tracked = {"min_distance_robot_moving_m": float(moving) if np.isfinite(moving) else None,
               "blind_driving_s": float(s["blind_rows"][0] * c.T),
               "track_lost_s": float(s["unconfirmed_rows"][0] * c.T),
               "phantom_s": float(s["phantom_rows"][0] * c.T)}
    result = metrics.outcome(task.scenario.name, c, arrival, s["bearing"][0], s["min_distance"][0],
                             s["path"][0], s["t_last"][0], tracked)
    rows = int(s["rows"][0])
    tracked = None if task.perfect else (rows - int(s["lost_rows"][0])) / rows
    lost = None if tracked is None else (1.0 - tracked) * rows * c.T
    angle = result["approach_angle_error_deg"]
    angle_ok = angle is None or abs(angle) <= np.rad2deg(metrics.ANGLE_TOLERANCE)
    failure = metrics.failure_reason(result["intercepted"], arrived, arrived or bool(s["reachable"][0]), lost,
                                     angle_ok, arrived or metrics.catchable_quadratic(*(float(x) for x in s["meeting"])))
    result.update(failure=failure, seed=task.scenario.seed, tracked_fraction=tracked)
    return result


def episode(task, rows):
    """The :class:`~interception.simulation.simulation.Episode` of a rollout's rows (n x ROW.size)."""
    rows = rows[rows[:, ROW.slice("active")][:, 0] > 0]

    def col(name):
        block = rows[:, ROW.slice(name)]
        return block[:, 0] if block.shape[1] == 1 else block

    mode = np.array([_policy.MODES[int(m)] for m in col("mode")])
    stops = np.flatnonzero(mode == "stop")
    sensing = {"sensing": "perfect"} if task.perfect else \
        {"sensing": "camera-ekf", "tracked_fraction": float(np.mean(col("tracked") > 0))}
    ep = simulation.Episode(
        scenario=task.scenario, config=task.config, t=col("t"), pose=col("pose"), person=col("person"),
        person_velocity=col("person_velocity"), estimate=col("estimate"), command=col("command"), mode=mode,
        errors=col("errors"), V=col("V"), distance=col("distance"), bearing=col("bearing"),
        saturation=col("saturation"), arrival_index=int(stops[0]) if stops.size else None, sensing=sensing,
        track=col("track"))
    ep.metrics = metrics.summarize(ep)
    return ep


def cpu_count():
    """Cores available to this process."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1
