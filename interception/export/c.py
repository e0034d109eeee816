"""The controller and the estimator as a C99 library: ``interception export c DIR``.

One control step of a robot loop is one casadi Function, :func:`step_function`:
the filter's step of :func:`~interception.batch.episode_step.filter_function` (predict
over the last period with the odometry's (v, omega), then initialise, or gate
and update, with the latest detection) followed by the controller of
:func:`~interception.batch.episode_step.control_function` (the policy of
:mod:`~interception.control.policy`, eqs. 8-14, with the latched stop). They are the
Functions the batch engine runs and the tests hold equal to the readable
:class:`~interception.simulation.sensing.CameraEKF` + :class:`~interception.InterceptionController`.
The filter is the one of the sensing's model of the person's motion
(``EstimationConfig.model``, ``export c --prediction-model``): the
constant-velocity EKF of eq. (7) (``"cv"``), or the tracked IMM of
:func:`~interception.batch.imm_step.filter_function` (``"imm"``, and ``"ct"``, its
turning model alone), whose turn rate the policy predicts with, kept for ever or
fading at ``turn_fade`` (``export c --turn-fade RATE``, the policy's variant
``prediction="fade"``). The configuration struct says which it was generated
for (``prediction_model``, ``INTERCEPTION_FADING_TURN``) and refuses another.
The camera itself (pointing, frames) is the robot's: the library takes the
detections the robot's detector reports.

The composition is wired by the Functions' input and output names, and the
configuration by the names of their parameter layouts, so that an input or a
parameter appended to the policy or the filter appears in the C library's
configuration struct and state without changes here.

What :func:`export` writes into DIR:

* generated from the Functions (the C part of ``interception regenerate
  --check``, see :func:`check`): ``interception_casadi_step.c/.h`` (casadi's
  ``CodeGenerator``; the step has no heap allocation, its work arrays are
  sized here and live in the caller's struct) and ``interception_config.h/.c``
  (the configuration struct, its defaults, its checks, the initial state);
* hand-written (``templates/``): ``interception.h`` (the API), ``interception.c``,
  ``example.c`` and a ``Makefile`` building ``libinterception.a`` and the
  example with ``-std=c99 -Wall -Wextra -Werror -O2``, needing only libm;
* ``episode.csv``: one default episode of the Python simulation (camera + the filter),
  the detections and odometry of each control step and the commands the Python
  path computed; the example replays it through the library and reports the
  largest difference.
"""

import functools
import hashlib
import json
import math
import pathlib
import re
import shutil
import subprocess
import sys
import tempfile

import casadi as ca
import numpy as np

from interception.simulation import scenarios
from interception.batch import episode_step
from interception.batch import batch
from interception.batch import imm_step
from interception.control import policy as _policy
from interception.control.controller import MAX_TURN_FADE
from interception.batch.episode_step import CONTROL_PARAMETERS, Layout
from interception.estimation.imm import SENSING_MODELS

#: The casadi Function's (and its C symbol's) name.
NAME = "interception_casadi_step"
TEMPLATES = pathlib.Path(__file__).resolve().parent / "templates"
#: The hashes of the generated C, checked by ``interception regenerate --check``.
MANIFEST = pathlib.Path(__file__).resolve().parent / "manifest.json"
#: Files generated from the Functions.
GENERATED = (f"{NAME}.c", f"{NAME}.h", "interception_config.h", "interception_config.c")
#: Files copied from ``templates/``.
HAND_WRITTEN = ("interception.h", "interception.c", "example.c", "Makefile")
#: Inputs and outputs of :func:`step_function`, in the order ``interception.c`` passes them.
INPUTS = ("memory", "detection", "detected", "odometry", "parameters")
OUTPUTS = ("memory_next", "command", "mode", "estimate", "tracked")
#: The flags the Makefile builds with.
CFLAGS = ("-std=c99", "-Wall", "-Wextra", "-Werror", "-O2")

#: What each parameter is, for the comments of the configuration struct.
DOCS = {
    "beta": "approach angle, eq. (12), rad, in [-pi, pi]",
    "tau": "fixed prediction horizon n T, s (used with the fixed horizon)",
    "k1": "gain of eq. (14), 1/s",
    "k2": "gain of eq. (14), 1/s",
    "v_max": "linear speed limit, m/s",
    "omega_max": "angular speed limit, rad/s",
    "d_stop": "stand-off distance, m",
    "e_switch": "below this distance to the goal the switch law replaces eq. (14), m",
    "v_walk_min": "slower targets are approached along the line of sight (blended up to 2 v_walk_min), m/s",
    "T": "control period, s",
    "v_plan": "speed assumed for the time to go, m/s",
    "tau_max": "longest prediction, s (0: no prediction)",
    "brake": "near the person |v| <= brake (distance - d_stop), 1/s; brake T < 1",
    "stop_margin": "allowance for the error of the estimated distance, m (with a binding a_max, at least 3 sigma_r)",
    "v_person_max": "fastest a person may close beyond their estimate while unseen, m/s",
    "unseen_after": "nominal interval between detections, s",
    "reach_width": "out of reach: the heading turns to the goal's line of sight over this ratio of speeds",
    "sight_radius": "near the arrival the heading is the goal's line of sight within this distance, m (0: off)",
    "q": "intensity of the person's white acceleration per axis, m^2/s^3",
    "gate": "NIS threshold of the chi-square gate",
    "sigma_velocity0": "initial velocity standard deviation per axis, m/s",
    "reinit_after": "a track without an accepted detection for this long is lost, s",
    "max_rejections": "so many rejected detections in a row lose the track",
    "filter_sigma_depth0": "depth noise floor of the detector, m",
    "filter_depth_fraction": "depth noise per metre of range",
    "filter_sigma_bearing": "bearing noise of the detector, rad",
    "turn_fade": "the person's turn is predicted to fade at this rate, 1/s (with the fading turn only)",
    "q_cv": "white world acceleration of the IMM's straight model, m^2/s^3 per axis",
    "q_ct": "white world acceleration of the IMM's turning model, m^2/s^3 per axis",
    "q_turn": "random walk of the turning model's turn rate, rad^2/s^3",
    "sojourn_cv": "mean time a person keeps walking straight, s",
    "sojourn_ct": "mean time a person keeps turning, s",
    "mu_ct": "probability of the turning model at the first detection",
    "sigma_turn0": "initial turn-rate standard deviation, rad/s",
}
#: Allowed ranges (low, low excluded, high, high excluded) checked by
#: ``interception_config_check``; the configuration dataclasses check the same.
#: A parameter not named here must be finite.
BOUNDS = {
    "beta": (-math.pi, False, math.pi, False),
    "tau": (0.0, False, None, False),
    "k1": (0.0, True, None, False), "k2": (0.0, True, None, False),
    "v_max": (0.0, True, None, False), "omega_max": (0.0, True, None, False),
    "d_stop": (0.0, True, None, False), "T": (0.0, True, None, False),
    "e_switch": (0.0, False, None, False), "v_walk_min": (0.0, True, None, False),
    "v_plan": (0.0, True, None, False), "tau_max": (0.0, False, None, False),
    "brake": (0.0, True, "1 / T", True), "stop_margin": (0.0, False, None, False),
    "v_person_max": (0.0, False, None, False), "unseen_after": (0.0, False, None, False),
    "reach_width": (0.0, True, 1.0, False),
    "sight_radius": (0.0, False, 10.0, False),
    "q": (0.0, False, None, False), "gate": (0.0, True, None, False),
    "sigma_velocity0": (0.0, True, None, False), "reinit_after": (0.0, True, None, False),
    "max_rejections": (1.0, False, None, False),
    "filter_sigma_depth0": (0.0, False, None, False), "filter_depth_fraction": (0.0, False, None, False),
    "filter_sigma_bearing": (0.0, True, None, False),
    "q_cv": (0.0, False, None, False), "q_ct": (0.0, False, None, False), "q_turn": (0.0, False, None, False),
    "sojourn_cv": (0.0, True, None, False), "sojourn_ct": (0.0, True, None, False),
    "mu_ct": (0.0, True, 1.0, True), "sigma_turn0": (0.0, True, None, False),
}
_C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile "
    "while".split())


def variant(scenario=None):
    """The structural choices of ``scenario``'s controller and filter (the default scenario's by default):
    (labels, prediction, goal, horizon, process, measurement, model), ``model`` the sensing's model of
    the person's motion (``EstimationConfig.model``: "cv", "ct", "imm" or "imm3")."""
    scenario = scenario or scenarios.get(scenarios.DEFAULT)
    return (*batch.variant(batch.Task(scenario, scenario.controller))[:6], scenario.estimation.model)


def with_model(scenario=None, model=None, turn_fade=None):
    """``scenario`` (the default one) with the sensing's ``model`` of the person's motion and the
    controller's ``turn_fade`` (1/s) where given: what ``interception export c`` is generated for."""
    scenario = scenario or scenarios.get(scenarios.DEFAULT)
    if model is not None:
        scenario = scenario.replace(estimation=scenario.estimation.replace(model=model))
    if turn_fade is not None:
        scenario = scenario.replace(controller=scenario.controller.replace(turn_fade=turn_fade))
    return scenario


# ---------------------------------------------------------------- layouts
def _filter(model, process="derived", measurement="range-bearing"):
    """(Function, state layout, parameter layout) of the filter of ``model``: the
    constant-velocity EKF of eq. (7), or the tracked IMM (``imm_step``) for "imm" and "ct"."""
    if model not in SENSING_MODELS:
        raise ValueError(f"model must be one of {', '.join(SENSING_MODELS)}, got {model!r}")
    if model == "cv":
        return (episode_step.filter_function(process, measurement), episode_step.FILTER_STATE,
                episode_step.FILTER_PARAMETERS)
    return (imm_step.filter_function(measurement, model), *imm_step.layouts(model))


def parameter_layout(model="cv"):
    """The configuration: the controller's parameters, then the filter's not already among them."""
    fields = list(CONTROL_PARAMETERS.fields)
    fields += [f for f in _filter(model)[2].fields if f[0] not in CONTROL_PARAMETERS.names]
    for name, _ in fields:
        if not re.fullmatch(r"[A-Za-z_]\w*", name) or name in _C_KEYWORDS:
            raise ValueError(f"parameter {name!r} cannot be a field of the C configuration struct")
    return Layout(*fields)


def memory_layout(control, model="cv"):
    """What the step carries: the filter's state, the policy's last output, the latched stop."""
    return Layout(*_filter(model)[1].fields, ("last", control.numel_in(control.index_in("last"))), ("stopped", 1))


def _call(function, sources, what):
    """``function``'s outputs by name, its inputs taken from ``sources`` by name."""
    missing = [n for n in function.name_in() if n not in sources]
    if missing:
        raise ValueError(f"the C export does not know where {what}'s input(s) {', '.join(missing)} come from")
    return dict(zip(function.name_out(), function.call([sources[n] for n in function.name_in()])))


def _control(labels, prediction, goal, horizon, model):
    """The controller; with a turning walker's filter it predicts with the filter's turn rate."""
    return episode_step.control_function(labels, prediction, goal, horizon, turning=model != "cv")


@functools.cache
def step_function(labels="consistent", prediction="target", goal="stand-off", horizon="continuous",
                  process="derived", measurement="range-bearing", model="cv"):
    """One control step as a casadi Function.

    ``(memory, detection, detected, odometry, parameters) -> (memory_next,
    command, mode, estimate, tracked)``: ``detection`` = (depth m, bearing rad
    in the base frame), used when ``detected`` is 1; ``odometry`` = (v, omega),
    the robot's velocity over the last control period; ``command`` = (v, omega)
    to apply now; ``mode`` as ``policy.MODES``; ``estimate`` = (xi1, xi2,
    vtx_R, vty_R); ``tracked`` 1 while the track is not lost. Until the first
    detection the command is (0, 0) and the mode "stop" (not latched).
    ``model``: the filter, "cv" (eq. 7's EKF) or the tracked IMM ("imm"; "ct"
    its turning model alone), whose turn rate ``omega_t`` the policy predicts
    with. Layouts: :func:`memory_layout`, :func:`parameter_layout`.
    """
    filt, filter_state, filter_parameters = _filter(model, process, measurement)
    control = _control(labels, prediction, goal, horizon, model)
    memory, params = memory_layout(control, model), parameter_layout(model)
    M, P = ca.SX.sym("memory", memory.size), ca.SX.sym("parameters", params.size)
    z, detected, odometry = ca.SX.sym("detection", 2), ca.SX.sym("detected"), ca.SX.sym("odometry", 2)
    m, p = memory.split(M), params.split(P)

    f = _call(filt, {"filter_state": filter_state.join(m), "z": z, "detected": detected, "applied": odometry,
                     "parameters": filter_parameters.join(p)}, "the filter")
    c = _call(control, {**f, "last": m["last"], "arrived": m["stopped"],
                        "parameters": CONTROL_PARAMETERS.join(p)}, "the controller")
    new = filter_state.split(f["filter_state_next"])
    # Before the first detection there is no one to drive to: stand still, latch nothing.
    # (In the simulation the camera locks on at the first step, so this never happens there.)
    seen = new["acquired"]
    command = ca.if_else(seen, c["command"], ca.DM.zeros(2))
    mode = ca.if_else(seen, c["mode"], _policy.STOP)
    new.update(last=ca.if_else(seen, c["last_next"], m["last"]),
               stopped=ca.logic_or(m["stopped"], ca.logic_and(seen, c["mode"] == _policy.STOP)))
    return ca.Function(NAME, [M, z, detected, odometry, P],
                       [memory.join(new), command, mode, f["estimate"], f["tracked"]],
                       list(INPUTS), list(OUTPUTS))


def defaults(scenario=None):
    """(parameters, initial memory) of ``scenario`` (the default scenario's), as vectors
    in the layouts of :func:`step_function`: the values the batch engine gives its step."""
    scenario = scenario or scenarios.get(scenarios.DEFAULT)
    task = batch.Task(scenario, scenario.controller, False)
    choices = variant(scenario)
    model = choices[6]
    sensing = batch.SENSING_OF_MODEL[model]
    values, state = batch.parameters(task), batch.initial_state(task, sensing)
    S, Q = episode_step.state_layout(sensing), episode_step.PARAMETERS
    control = _control(*choices[:4], model)
    memory, params = memory_layout(control, model), parameter_layout(model)
    p = np.concatenate([values[Q.slice(n)] for n in params.names])
    m = np.concatenate([state[S.slice(n)] if n in S.names else np.zeros(size) for n, size in memory.fields])
    return p, m


class Step:
    """:func:`step_function` called from Python through casadi's ``FunctionBuffer``
    (no conversion of arguments): the C library's step, in casadi's virtual machine.

    Examples
    --------
    >>> step = Step()
    >>> v, omega, mode = step((6.0, 0.4), (0.0, 0.0))  # the first detection: 6 m at 0.4 rad
    >>> mode, round(v, 3)
    ('approach', 1.0)
    """

    def __init__(self, scenario=None):
        self.function = step_function(*variant(scenario))
        self.parameters, self._initial = defaults(scenario)
        f = self.function
        self._args = [np.zeros(f.nnz_in(i)) for i in range(f.n_in())]
        self._res = [np.zeros(f.nnz_out(i)) for i in range(f.n_out())]
        self._buffer, self._evaluate = f.buffer()
        for i, a in enumerate(self._args):
            self._buffer.set_arg(i, memoryview(a))
        for i, r in enumerate(self._res):
            self._buffer.set_res(i, memoryview(r))
        self._args[4][:] = self.parameters
        self.reset()

    def reset(self):
        """A new interception: no track, the stop released."""
        self._args[0][:] = self._initial

    @property
    def estimate(self):
        """(xi1, xi2, vtx_R, vty_R) after the last step."""
        return tuple(self._res[3].tolist())

    @property
    def tracked(self):
        return bool(self._res[4][0])

    def __call__(self, detection, odometry):
        """(v, omega, mode) for the latest ``detection`` (depth, bearing) or None,
        and the robot's (v, omega) over the last period. No checks: the robot
        loop's fast path."""
        memory, z, detected, odom = self._args[:4]
        if detection is None:
            detected[0] = 0.0
        else:
            z[0], z[1] = detection
            detected[0] = 1.0
        odom[0], odom[1] = odometry
        self._evaluate()
        memory[:] = self._res[0]
        command = self._res[1]
        return float(command[0]), float(command[1]), _policy.MODES[int(self._res[2][0])]


# ---------------------------------------------------------------- C sources
def _silence_unused(text):
    """casadi's generated functions do not use every parameter (the work arrays of
    a function that needs none, ``mem``): mark them used, for -Wextra -Werror."""
    definition = re.compile(r"^((?:static |CASADI_SYMBOL_EXPORT )[^\n;]*?\b\w+\(([^()]*)\)) \{$", re.M)

    def mark(match):
        params = [p.strip() for p in match.group(2).split(",") if p.strip() not in ("", "void")]
        names = [re.findall(r"\w+", p)[-1] for p in params]
        return match.group(0) + "".join(f"\n  (void){n};" for n in names)

    return definition.sub(mark, text)


def _literal(x):
    x = float(x)
    if not math.isfinite(x):
        raise ValueError(f"a default parameter must be finite, got {x!r}")
    text = repr(x)
    return text if any(c in text for c in ".en") else text + ".0"


def _bound_check(name, bound):
    low, low_open, high, high_open = bound
    x = f"c->{name}"
    tests, words = [f"!isfinite({x})"], []
    if low is not None:
        tests.append(f"{x} {'<=' if low_open else '<'} {_literal(low)}")
        words.append(f"{'>' if low_open else '>='} {'-pi' if low == -math.pi else format(low, 'g')}")
    if high == "1 / T":  # brake: one sample never covers the clearance
        tests.append(f"{x} {'>=' if high_open else '>'} 1.0 / c->T")
        words.append(f"{'<' if high_open else '<='} 1/T")
    elif high is not None:
        tests.append(f"{x} {'>=' if high_open else '>'} {_literal(high)}")
        words.append(f"{'<' if high_open else '<='} {'pi' if high == math.pi else format(high, 'g')}")
    message = f"{name} must be a finite number{' ' + ' and '.join(words) if words else ''}"
    return f"    if ({' || '.join(tests)}) return \"{message}\";"


#: The values of the configuration's ``prediction_model`` (``EstimationConfig.model``).
MODEL_CODES = {m: i for i, m in enumerate(SENSING_MODELS)}
#: What each model's filter is, for the header.
MODEL_DOCS = {"cv": "the constant-velocity EKF of eq. (7)", "ct": "the turning walker's EKF (coordinated turn)",
              "imm": "the IMM of the straight and the turning walker",
              "imm3": "the IMM of the straight walker, the turning walker and the steady turn"}


def _model_checks(model, fading):
    """The checks that the configuration asks for the step the library was generated for."""
    others = " or ".join(f"--prediction-model {m}" for m in SENSING_MODELS if m != model)
    checks = [f"    if (c->prediction_model != INTERCEPTION_PREDICTION_MODEL) return \"prediction_model must be "
              f"INTERCEPTION_MODEL_{model.upper()}: the library was generated for the {model} filter (export it "
              f"again with {others} for another)\";"]
    if fading:
        checks.append(_bound_check("turn_fade", (0.0, False, MAX_TURN_FADE, False)))
    else:
        checks.append("    if (c->turn_fade != 0.0) return \"turn_fade must be 0: the library predicts a turn kept "
                      "for ever (export it again with --turn-fade RATE for a fading one)\";")
    return checks


def _config_sources(function, params, memory, p0, m0, model="cv", fading=False):
    fields, packs, sets = [], [], []
    for name, size in params.fields:
        a, b = params.offsets[name]
        doc = DOCS.get(name, "see the Python package's configuration")
        if size == 1:
            fields.append(f"    double {name};  /* {doc} */")
            packs.append(f"    p[{a}] = c->{name};")
            sets.append(f"    c->{name} = {_literal(p0[a])};")
        else:
            fields.append(f"    double {name}[{size}];  /* {doc} */")
            packs += [f"    p[{a + i}] = c->{name}[{i}];" for i in range(size)]
            sets += [f"    c->{name}[{i}] = {_literal(p0[a + i])};" for i in range(size)]
    checks = [_bound_check(n, BOUNDS.get(n, (None, False, None, False)))
              for n, s in params.fields if s == 1 and n != "turn_fade"]
    checks += _model_checks(model, fading)
    fields.append(f"    int prediction_model;  /* the filter of the person's motion: INTERCEPTION_MODEL_{model.upper()}, "
                  f"the one the step was generated for */")
    sets.append(f"    c->prediction_model = INTERCEPTION_MODEL_{model.upper()};")
    models = "\n".join(f"#define INTERCEPTION_MODEL_{m.upper()} {i}  /* {MODEL_DOCS[m]} */"
                        for m, i in MODEL_CODES.items())
    modes = "\n".join(f"#define INTERCEPTION_{m.upper()} {i}  /* mode {m!r} */" for i, m in enumerate(_policy.MODES))
    layout = "\n".join(f" *   {name}: {a}..{b - 1}" for name, (a, b) in memory.offsets.items())
    header = f"""/* Generated by `interception export c` from the package's casadi Functions: do not edit. */
#ifndef INTERCEPTION_CONFIG_H
#define INTERCEPTION_CONFIG_H

#ifdef __cplusplus
extern "C" {{
#endif

/* The configuration: the controller's parameters, then the filter's. SI units, radians. */
typedef struct interception_config {{
{chr(10).join(fields)}
}} interception_config;

{modes}

/* The filters of the person's motion (the configuration's prediction_model), and this library's. */
{models}
#define INTERCEPTION_PREDICTION_MODEL INTERCEPTION_MODEL_{model.upper()}
/* 1: the goal is predicted with the person's turn fading at turn_fade; 0: with the turn kept (turn_fade 0). */
#define INTERCEPTION_FADING_TURN {int(fading)}

#define INTERCEPTION_N_PARAMETERS {params.size}
/* The step's state (the filter's state, the last command, the latched stop):
{layout}
 */
#define INTERCEPTION_N_MEMORY {memory.size}
/* Work arrays of the generated step, sized here so that the step allocates nothing. */
#define INTERCEPTION_SZ_ARG {function.sz_arg()}
#define INTERCEPTION_SZ_RES {function.sz_res()}
#define INTERCEPTION_SZ_IW {function.sz_iw()}
#define INTERCEPTION_SZ_W {function.sz_w()}

/* The defaults: the Python package's default scenario (camera noise model included),
 * with the filter and the prediction the library was generated for. */
void interception_config_default(interception_config *c);
/* NULL when every field is allowed, else a message naming the first that is not and its range. */
const char *interception_config_check(const interception_config *c);
/* The configuration as the step's parameter vector (INTERCEPTION_N_PARAMETERS). */
void interception_config_pack(const interception_config *c, double *p);
/* The state of a new interception (INTERCEPTION_N_MEMORY). */
void interception_memory_initial(double *m);

#ifdef __cplusplus
}}
#endif

#endif
"""
    initial = "\n".join(f"    m[{i}] = {_literal(x)};" for i, x in enumerate(m0))
    source = f"""/* Generated by `interception export c` from the package's casadi Functions: do not edit. */
#include <math.h>
#include <stddef.h>

#include "interception_config.h"

void interception_config_default(interception_config *c) {{
{chr(10).join(sets)}
}}

const char *interception_config_check(const interception_config *c) {{
{chr(10).join(checks)}
    return NULL;
}}

void interception_config_pack(const interception_config *c, double *p) {{
{chr(10).join(packs)}
}}

void interception_memory_initial(double *m) {{
{initial}
}}
"""
    return header, source


def sources(scenario=None):
    """The generated C files, {name: text}, for ``scenario``'s structural choices and defaults."""
    choices = variant(scenario)
    model = choices[6]
    function = step_function(*choices)
    control = _control(*choices[:4], model)
    p0, m0 = defaults(scenario)
    with tempfile.TemporaryDirectory() as work:
        generator = ca.CodeGenerator(f"{NAME}.c", {"with_header": True})
        generator.add(function)
        generator.generate(work + "/")
        files = {name: (pathlib.Path(work) / name).read_text() for name in (f"{NAME}.c", f"{NAME}.h")}
    files[f"{NAME}.c"] = _silence_unused(files[f"{NAME}.c"])
    files["interception_config.h"], files["interception_config.c"] = _config_sources(
        function, parameter_layout(model), memory_layout(control, model), p0, m0, model, choices[1] == "fade")
    return files


# ---------------------------------------------------------------- the episode log
#: Columns of ``episode.csv``: what the robot gives the step, then what the Python path commanded.
LOG_COLUMNS = ("t", "detected", "depth", "bearing", "v_odom", "omega_odom", "v", "omega", "mode")


def episode_log(scenario=None, seed=None):
    """One episode of the Python simulation (camera + EKF), as the rows of ``episode.csv``
    (an array, columns ``LOG_COLUMNS``): per control step, the detection the filter used
    (or none), the odometry (the command applied over the last period) and the command."""
    from .record import record

    scenario = scenario or scenarios.get(scenarios.DEFAULT)
    if seed is not None:
        scenario = scenario.replace(seed=seed)
    return log_rows(record(scenario))


def log_rows(recording):
    """The rows of ``episode.csv`` (:func:`episode_log`) of a recorded episode (``record.record``)."""
    episode, detections, _ = recording
    rows = []
    previous = (0.0, 0.0)
    for k, t in enumerate(episode.t):
        if len(detections[k]) > 1:
            raise ValueError(f"step {k} has {len(detections[k])} detections; the log holds one per step "
                             "(camera latency must be 0)")
        d = detections[k][0] if detections[k] else None
        v, omega = episode.command[k]
        rows.append((t, d is not None, d.depth if d else 0.0, d.bearing if d else 0.0, *previous, v, omega,
                     _policy.MODES.index(episode.mode[k])))
        previous = (v, omega)
    return np.array(rows, dtype=float)


def write_log(rows, path):
    with open(path, "w") as out:
        out.write(",".join(LOG_COLUMNS) + "\n")
        for row in rows:
            out.write(",".join(repr(float(x)) if i not in (1, 8) else str(int(x)) for i, x in enumerate(row)) + "\n")


# ---------------------------------------------------------------- export and check
def export(directory, scenario=None, build=False):
    """Write the C library into ``directory`` (created if missing); with ``build``, run ``make``
    there. Returns the names of the files written."""
    directory = pathlib.Path(directory)
    if directory.exists() and not directory.is_dir():
        raise ValueError(f"DIR must be a directory, got the file {str(directory)!r}")
    directory.mkdir(parents=True, exist_ok=True)
    files = sources(scenario)
    for name, text in files.items():
        (directory / name).write_text(text)
    for name in HAND_WRITTEN:
        shutil.copyfile(TEMPLATES / name, directory / name)
    write_log(episode_log(scenario), directory / "episode.csv")
    if build:
        make(directory)
    return sorted([*files, *HAND_WRITTEN, "episode.csv"])


def make(directory, target="all"):
    """Run ``make`` in ``directory``; a ValueError with the compiler's first error if it fails."""
    try:
        result = subprocess.run(["make", "-s", "-C", str(directory), target], capture_output=True, text=True)
    except OSError as exc:
        raise ValueError(f"building the C library needs make and a C compiler ({exc})") from None
    if result.returncode != 0:
        lines = (result.stderr or result.stdout).strip().splitlines()
        raise ValueError(f"building the C library failed: {lines[0] if lines else result.returncode}")


def _digest(text):
    return hashlib.sha256(text.encode()).hexdigest()


#: The libraries ``interception regenerate --check`` keeps current, by name: the default
#: scenario with (the sensing's model, the controller's turn_fade), one of each structure of
#: ``export c --prediction-model cv|ct|imm [--turn-fade RATE]`` (the turning walker's EKF
#: alone, "ct", is the IMM's step with turn_only fixed, and is not recorded apart).
CHECKED = {"cv": ("cv", 0.0), "imm": ("imm", 0.0), "imm-fade": ("imm", 0.5)}


def manifest():
    """What ``MANIFEST`` records: the casadi version and a hash of each generated file of
    each library of ``CHECKED``, named ``LIBRARY/FILE``."""
    files = {}
    for library, (model, fade) in CHECKED.items():
        for name, text in sources(with_model(model=model, turn_fade=fade)).items():
            files[f"{library}/{name}"] = _digest(text)
    return {"generator": "interception regenerate", "casadi_version": ca.__version__, "files": dict(sorted(files.items()))}


def write_manifest():
    MANIFEST.write_text(json.dumps(manifest(), indent=2) + "\n")
    return MANIFEST


def check():
    """Reasons the exported C is stale (empty when up to date): a generated file
    whose hash differs from the committed manifest's, or one missing from it."""
    if not MANIFEST.exists():
        return [f"{MANIFEST.name} of the C export: missing"]
    recorded = json.loads(MANIFEST.read_text()).get("files", {})
    reasons = []
    for name, digest in manifest()["files"].items():
        if name not in recorded:
            reasons.append(f"C export {name}: not in the manifest")
        elif recorded.pop(name) != digest:
            reasons.append(f"C export {name}: stale (the Functions it is generated from changed)")
    reasons += [f"C export {name}: in the manifest but no longer generated" for name in recorded]
    return reasons


def main(argv=None):
    """``python -m interception.export.c [--check]``: rewrite (or check) the manifest."""
    argv = sys.argv[1:] if argv is None else argv
    if "--check" in argv:
        reasons = check()
        for r in reasons:
            print(f"stale: {r}", file=sys.stderr)
        return 1 if reasons else 0
    print(f"wrote {write_manifest()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
