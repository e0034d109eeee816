"""The closed loop's parts as python-control systems.

Each part is a ``control.nlsys`` with named signals, so that
``control.interconnect`` wires them by name and a user can swap any of them
for a model of their own, and use python-control's tools
(``input_output_response``, ``linearize``, ``find_eqpt``). Their update and
output functions call the generated casadi functions (or the casadi Functions
composed from them: :func:`~interception.batch.episode_step.filter_function`,
:func:`~interception.batch.episode_step.control_function`); no formula is written here. Output
functions are pure (python-control calls them many times per step).

Signals:

* :func:`robot`: inputs ``v, omega``; states and outputs ``x, y, theta``.
  Eq. (9) in continuous time, or sampled exactly over ``dt`` with the command
  held (the generated ``unicycle_step``, as :func:`~interception.simulation.simulation.simulate` moves it).
* :func:`person`: a walker; outputs ``x_t, y_t, v_tx, v_ty``; with ``halt``,
  input ``stop`` latches the person where they are (intercepted, they stand).
* :func:`sensing`: perfect sensing, static: pose and person -> ``xi1, xi2,
  vtx_R, vty_R`` (eqs. 3, 5).
* :func:`camera`: a noise-free detector, static: pose and person -> ``depth,
  bearing``.
* :func:`estimator`: the EKF of :class:`~interception.simulation.sensing.CameraEKF`, sampled:
  ``depth, bearing, detected, v, omega`` -> the estimate ``xi1, xi2, vtx_R,
  vty_R`` and ``tracked``.
* :func:`controller`: the policy with the stop latched after arrival,
  sampled: the estimate -> ``v, omega, mode, stop``.

:func:`closed_loop` interconnects them as the simulator does (all sampled at
T: python-control interconnects systems of one timebase only, and the robot
sampled exactly is the continuous one at the sampling instants).
:func:`error_system` is eq. (15) in continuous time and :func:`local_poles`
its linearisation at the fixed-goal equilibrium.
"""

import casadi as ca
import control as ct
import numpy as np

from interception.batch import episode_step
from interception import generated as G
from interception.control import policy as _policy
from interception.control.controller import FRESH_TRACK, ControllerConfig, InterceptionController
from interception.estimation.ekf import FilterConfig
from interception.estimation.ekf_step import NumpyFunction

POSE = ("x", "y", "theta")
COMMAND = ("v", "omega")
PERSON = ("x_t", "y_t", "v_tx", "v_ty")
ESTIMATE = ("xi1", "xi2", "vtx_R", "vty_R")
TRACK = _policy.TRACK
AIM = _policy.AIM
ERRORS = ("e", "alpha", "theta_e")
#: Where the controller's inputs hold the re-acquire bearing: after the estimate and the track.
_AIM = len(ESTIMATE) + len(TRACK)


def _timebase(dt):
    return 0 if dt is None else float(dt)


def _unicycle_rates():
    """Eq. (9) as d/d(dt) of the exact step at dt = 0: the rates the generated step integrates."""
    x, y, theta, v, omega, dt = (ca.SX.sym(n) for n in ("x", "y", "theta", "v", "omega", "dt"))
    step = ca.vertcat(*G.unicycle_step(x, y, theta, v, omega, dt))
    rates = ca.substitute(ca.jacobian(step, dt), dt, 0)
    return NumpyFunction(ca.Function("unicycle_rates", [x, y, theta, v, omega], [rates]))


def robot(dt=None, name="robot"):
    """The unicycle of eq. (9): continuous (``dt`` None or 0) or sampled exactly over ``dt``."""
    if dt:
        step = NumpyFunction(G.load("unicycle_step"))

        def update(t, x, u, params):
            return np.concatenate(step(*x, *u, dt))
    else:
        rates = _unicycle_rates()

        def update(t, x, u, params):
            return rates(*x, *u)[0].ravel()
    return ct.nlsys(update, lambda t, x, u, params: x, inputs=COMMAND, outputs=POSE, states=POSE,
                    dt=_timebase(dt), name=name)


def person(walker, dt=None, halt=True, name="person"):
    """The person walking ``walker`` (``state(t) -> (position, velocity)`` in F_W).

    With ``halt`` (sampled only): input ``stop``; from the step after the first
    ``stop`` the person stands where they were then (states ``halted, x_h, y_h``).
    """
    if not halt:
        def output(t, x, u, params):
            position, velocity = walker.state(t)
            return np.concatenate([position, velocity])
        return ct.nlsys(None, output, inputs=(), outputs=PERSON, dt=None if dt is None else float(dt), name=name)
    if not dt:
        raise ValueError("dt must be a sampling period > 0 for a person who halts (the halt is latched per step)")

    def output(t, x, u, params):
        if x[0]:
            return np.array([x[1], x[2], 0.0, 0.0])
        position, velocity = walker.state(t)
        return np.concatenate([position, velocity])

    def update(t, x, u, params):
        if x[0] or not u[0]:
            return x
        return np.array([1.0, *walker.state(t)[0]])

    return ct.nlsys(update, output, inputs=("stop",), outputs=PERSON, states=("halted", "x_h", "y_h"),
                    dt=float(dt), name=name)


def sensing(name="sensing"):
    """Perfect sensing: the true relative state, eqs. (3) and (5), and a fresh
    confirmed track (static)."""
    relative = NumpyFunction(G.load("relative_state"))

    def output(t, x, u, params):
        return np.concatenate([np.ravel(o) for o in relative(*u)] + [[FRESH_TRACK[n] for n in TRACK], [episode_step.NO_TRACK]])

    return ct.nlsys(None, output, inputs=POSE + PERSON, outputs=ESTIMATE + TRACK + AIM, dt=None, name=name)


def camera(name="camera"):
    """A noise-free detector: the person's depth and bearing in F_R (static)."""
    relative = NumpyFunction(G.load("relative_state"))
    measure = NumpyFunction(G.load("measure_range_bearing"))

    def output(t, x, u, params):
        xi1, xi2, vtx, vty = (o.item() for o in relative(*u))
        return np.concatenate(measure(vtx, vty, xi1, xi2))

    return ct.nlsys(None, output, inputs=POSE + PERSON, outputs=("depth", "bearing"), dt=None, name=name)


def estimator(config=None, dt=0.02, name="estimator"):
    """The EKF of :class:`~interception.simulation.sensing.CameraEKF`, sampled at ``dt``.

    Inputs ``depth, bearing`` (a detection, used when ``detected`` is nonzero)
    and ``v, omega`` (the command of this step, applied until the next).
    States: the filter's (``episode_step.FILTER_STATE``: x, P column-major,
    time since the last accepted detection, rejections in a row, initialised)
    and the command applied over the last step, with which the next step's
    prediction runs. Outputs: the estimate, ``tracked`` and the track
    (``TRACK``: ``track_age``, ``track_confirmed``, ``sigma_pos``, ``sigma_r``, ``sigma_c``) and
    ``reacquire_bearing``. The first
    detection initialises the filter; before it, the estimate is a placeholder.
    """
    config = config or FilterConfig()
    f = NumpyFunction(episode_step.filter_function(config.process, config.measurement))
    p = dict(T=float(dt), q=config.q, gate=config.gate, sigma_velocity0=config.sigma_velocity0,
             reinit_after=config.reinit_after, max_rejections=config.max_rejections,
             filter_sigma_depth0=config.sigma_depth0, filter_depth_fraction=config.depth_fraction,
             filter_sigma_bearing=config.sigma_bearing, confirm_hits=config.confirm_hits,
             confirm_window=config.confirm_window, clutter=config.clutter)
    parameters = np.array([p[n] for n in episode_step.FILTER_PARAMETERS.names], float)
    n = episode_step.FILTER_STATE.size
    states = [f"filter_{i}" for i in range(n)] + ["v_applied", "omega_applied"]

    def run(x, u):
        return f(x[:n], u[:2], u[2], x[n:], parameters)

    def update(t, x, u, params):
        return np.concatenate([run(x, u)[0].ravel(), u[3:5]])

    def output(t, x, u, params):
        _, estimate, tracked, track, aim = run(x, u)
        return np.concatenate([estimate.ravel(), tracked.ravel(), track.ravel(), aim.ravel()])

    return ct.nlsys(update, output, inputs=("depth", "bearing", "detected") + COMMAND,
                    outputs=ESTIMATE + ("tracked",) + TRACK + AIM, states=states, dt=float(dt), name=name)


def estimator_initial_state():
    """The estimator's state before the first detection (placeholders, finite)."""
    x = np.zeros(episode_step.FILTER_STATE.size + 2)
    x[episode_step.FILTER_STATE.slice("x")] = (0.0, 0.0, 1.0, 0.0)
    x[episode_step.FILTER_STATE.slice("P")] = np.eye(4).ravel()
    return x


def controller(config=None, name="controller"):
    """The interception controller (:class:`~interception.InterceptionController`), sampled at
    ``config.T``, with the stop latched after the arrival as in the simulator.

    Inputs: the estimate, the track (``TRACK``) and ``AIM``. States: the policy's
    previous output (used by the paper's prediction) and ``arrived``. Outputs:
    the command ``v, omega``, ``mode`` (0 approach, 1 settle, 2 stop, 3
    reacquire) and ``stop`` (1 from the arrival on).
    """
    config = config or ControllerConfig()
    f = NumpyFunction(episode_step.control_function(config.labels, config.policy_prediction, config.goal,
                                                    config.horizon_mode))
    parameters = np.array(InterceptionController(config).parameters, float)

    def output(t, x, u, params):
        command, mode, _ = f(u[:4], x[:2], x[2], parameters, u[4:_AIM], u[_AIM])
        mode = mode.item()
        return np.array([*command.ravel(), mode, float(mode == _policy.STOP)])

    def update(t, x, u, params):
        _, mode, last = f(u[:4], x[:2], x[2], parameters, u[4:_AIM], u[_AIM])
        return np.array([*last.ravel(), float(bool(x[2]) or mode.item() == _policy.STOP)])

    return ct.nlsys(update, output, inputs=ESTIMATE + TRACK + AIM, outputs=COMMAND + ("mode", "stop"),
                    states=("v_last", "omega_last", "arrived"), dt=float(config.T), name=name)


def closed_loop(scenario, config=None, estimated=False, estimation=None):
    """The simulator's closed loop as one interconnected system, sampled at T.

    Robot, person (halting at the arrival), controller, and perfect
    :func:`sensing` or, with ``estimated``, the noise-free :func:`camera` and
    the :func:`estimator`, whose exogenous input ``detected`` says at which
    steps a frame is taken. Outputs: pose, person, estimate, command, mode.
    Initial state: :func:`initial_state`. The estimator is the constant-velocity EKF: with
    ``estimated``, the sensing's model (``EstimationConfig.model``) must be "cv".
    """
    config = config or scenario.controller
    T = config.T
    parts = [robot(T), person(scenario.walker, T), controller(config)]
    if estimated:
        model = (estimation or scenario.estimation).model
        if model != "cv":
            raise ValueError(f"estimation model must be 'cv' for the estimator system (the constant-velocity "
                             f"EKF of CameraEKF), got {model!r}")
        filter_config = (estimation or scenario.estimation).filter_config()
        parts += [camera(), estimator(filter_config, T)]
        inputs = ["estimator.detected"]
    else:
        parts.append(sensing())
        inputs = []
    source = "estimator" if estimated else "sensing"
    signals = [("robot", s) for s in POSE] + [("person", s) for s in PERSON[:2]] \
        + [(source, s) for s in ESTIMATE] + [("controller", s) for s in ("v", "omega", "mode")] \
        + ([("estimator", "tracked")] if estimated else [])
    return ct.interconnect(parts, inplist=inputs, inputs=["detected"] if estimated else [],
                           outlist=[f"{part}.{s}" for part, s in signals], outputs=[s for _, s in signals],
                           dt=T, name="closed_loop")


def initial_state(system, scenario):
    """The closed loop's initial state: the robot at the scenario's start, all else at rest."""
    x0 = {"robot": np.array(scenario.robot_start, float), "person": np.zeros(3), "controller": np.zeros(3),
          "estimator": estimator_initial_state()}
    return np.concatenate([x0[s.name] for s in system.syslist if s.nstates])


def simulate(scenario, config=None, duration=None, estimated=False, detected=None):
    """The closed loop through ``control.input_output_response`` over the
    scenario's time limit (rows at t = k T, as the simulator's). Returns the
    ``TimeResponseData``; ``detected`` (one value per step) is the frame schedule
    of the estimated loop (every step by default)."""
    config = config or scenario.controller
    steps = int(round((duration or scenario.duration) / config.T))
    system = closed_loop(scenario, config, estimated)
    t = np.arange(steps + 1) * config.T
    u = (np.ones(t.size) if detected is None else np.asarray(detected, float)) if estimated else 0.0
    return ct.input_output_response(system, t, u, initial_state(system, scenario))


# ---------------------------------------------------------------- local analysis
def error_system(vt_norm=1.2, sigma=0.0, k1=1.5, k2=6.0, name="error_system"):
    """Eq. (15): the error system closed by eq. (14), for a fixed goal (continuous,
    no inputs; states and outputs ``e, alpha, theta_e``), from the generated
    ``closed_loop``; the target speed ``vt_norm`` and ``sigma`` are held."""
    rates = NumpyFunction(G.load("closed_loop"))

    def update(t, x, u, params):
        return np.concatenate(rates(*x, sigma, vt_norm, k1, k2))

    return ct.nlsys(update, lambda t, x, u, params: x, inputs=(), outputs=ERRORS, states=ERRORS, dt=0,
                    name=name)


def local_poles(k1=1.5, k2=6.0, vt_norm=1.2, sigma=0.0):
    """The poles of eq. (15) linearised at its equilibrium e = alpha = theta_e = 0
    (``control.linearize``, forward differences with python-control's step 1e-6).

    At the equilibrium the robot stands at the goal facing the desired
    direction, so sigma = 0 there; other values show how the poles move with
    the gain factor k1 (1 + |v_t^R| cos^2 sigma).
    """
    from interception import validation as check

    for name, value in (("k1", k1), ("k2", k2)):
        check.positive(name, value)
    check.number("vt_norm", vt_norm, low=0.0)
    check.number("sigma", sigma, low=-np.pi, high=np.pi)
    linear = ct.linearize(error_system(vt_norm, sigma, k1, k2), np.zeros(3), [])
    return np.sort_complex(ct.poles(linear))
