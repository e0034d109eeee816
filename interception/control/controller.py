"""The interception controller: eq. (14) as a function, and as an object for
a robot's control loop.

Conventions: SI units, angles in radians, the robot frame F_R with x forward
and y to the left, commands as (v, omega).
"""

import functools
import math
import struct
from dataclasses import asdict, dataclass, field, replace
from typing import NamedTuple

import casadi as ca
import numpy as np

from interception.control import policy as _policy
from interception import validation as check
from interception.evaluate import evaluate


def control_law(e, alpha, theta_e, sigma, vt_norm, k1, k2):
    """Eq. (14), unsaturated: the commands (v, omega) for given error coordinates.

    ``v = k1 (1 + |v_t^R| cos^2 sigma) e cos(alpha)`` and
    ``omega = k2 alpha + k1 (1 + |v_t^R| cos^2 sigma) cos(alpha) sin(alpha) (1 + theta_e / alpha)``,
    evaluated in the form ``sin(alpha) + theta_e sinc(alpha)`` so that the
    removable singularity at alpha = 0 takes its limit exactly.

    Parameters
    ----------
    e : float or array_like
        Distance to the goal, eq. (10), in m; must be >= 0.
    alpha : float or array_like
        Bearing of the goal in the robot frame, in rad (consistent labels; see
        the errata).
    theta_e : float or array_like
        alpha - sigma: direction of the line to the goal in the desired frame, rad.
    sigma : float or array_like
        Desired heading relative to the current one, eq. (12), rad.
    vt_norm : float or array_like
        Target speed |v_t^R| in m/s, >= 0.
    k1, k2 : float or array_like
        Positive gains, 1/s.

    Returns
    -------
    v, omega : float or ndarray
        Linear (m/s) and angular (rad/s) velocity; floats for scalar inputs,
        arrays of the broadcast shape otherwise.

    Examples
    --------
    >>> v, omega = control_law(2.0, 0.0, 0.3, -0.3, 1.2, 0.5, 2.0)
    >>> round(v, 6), round(omega, 6)
    (2.095201, 0.31428)
    """
    args = (e, alpha, theta_e, sigma, vt_norm, k1, k2)
    if all(isinstance(a, (float, int)) for a in args):  # the robot loop's case: check cheaply
        for name, value in zip(_LAW_INPUTS, args):
            low, strict = _LAW_BOUNDS.get(name, (None, False))
            if low is None:
                check.number(name, value)
            else:
                check.number(name, value, low=low, low_open=strict)
        return evaluate("control_law", *args)
    check.finite_array("e", e, low=0.0)
    for name, value in (("alpha", alpha), ("theta_e", theta_e), ("sigma", sigma)):
        check.finite_array(name, value)
    check.finite_array("vt_norm", vt_norm, low=0.0)
    for name, value in (("k1", k1), ("k2", k2)):
        if np.any(check.finite_array(name, value) <= 0):
            raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
    return evaluate("control_law", *args)


_LAW_INPUTS = ("e", "alpha", "theta_e", "sigma", "vt_norm", "k1", "k2")
#: Lower bounds of the inputs of eq. (14): (bound, whether it is excluded).
_LAW_BOUNDS = {"e": (0.0, False), "vt_norm": (0.0, False), "k1": (0.0, True), "k2": (0.0, True)}


#: The fastest fading of a predicted turn, 1/s: a turn gone within 0.1 s (faster is a straight walker).
MAX_TURN_FADE = 10.0
#: Largest ``sight_radius``, m: beyond a few stand-off distances the line of sight is the
#: whole approach, no more the arrival.
MAX_SIGHT_RADIUS = 10.0


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of :class:`InterceptionController`, checked on construction.

    The defaults describe an indoor service robot (a differential-drive base
    of the Pioneer / TurtleBot class, 1.0 m/s and 1.5 rad/s), a 50 Hz control
    loop, and a stand-off of 1 m, the near edge of the social distance at
    which a person is comfortably addressed.
    """

    beta: float = 0.0  #: approach angle, eq. (12), rad; head-on for |beta| < pi/2
    predict: bool = True  #: predict the target (eq. 8); False aims at where it is now
    #: "continuous" (the time to reach the goal at v_plan, and where it cannot be met the
    #: least-lag time: a goal continuous in the estimate), "time-to-go" (the same, but tau_max
    #: where the goal cannot be met: the goal leaps) or "fixed" (n T)
    horizon_mode: str = "continuous"
    horizon: int = 50  #: n of eq. (8) for the fixed horizon, samples
    v_plan: float = 0.8  #: speed assumed for the time to go, m/s (below v_max: the robot also turns)
    tau_max: float = 10.0  #: longest prediction, s
    goal: str = "stand-off"  #: "stand-off" (d_stop in front of the person) or "person" (the paper's)
    T: float = 0.02  #: sampling period, s
    k1: float = 1.5  #: gain of eq. (14), 1/s
    k2: float = 6.0  #: gain of eq. (14), 1/s
    v_max: float = 1.0  #: linear speed limit, m/s
    omega_max: float = 1.5  #: angular speed limit, rad/s
    d_stop: float = 1.0  #: stand-off distance, m: v = 0 once the person is within d_stop + e_switch
    brake: float = 3.0  #: near the person |v| <= brake (distance - d_stop), 1/s; brake T < 1
    #: allowance for the error of the estimated distance, m: the stop acts this much early
    #: (about 3 standard deviations of the estimate at the stand-off; 0 for exact sensing).
    #: Where a_max T < v_max (a deceleration limit that binds), at least 3 sigma_r of the
    #: track (the estimated distance's standard deviation along the line of sight), for the
    #: braking plan and the stop band (generated ``braking_margin``)
    stop_margin: float = 0.1
    e_switch: float = 0.05  #: below this distance to the goal the switch law replaces eq. (14), m
    #: slower targets are approached along the line of sight (with the continuous horizon,
    #: blended up to 2 v_walk_min), m/s; > 0
    v_walk_min: float = 0.2
    labels: str = "consistent"  #: "consistent" (derived) or "paper" (eqs. 11-12 as printed)
    prediction: str = "target"  #: "target" (derived eq. 8) or "paper" (xi + xi_dot n T)
    #: the robot drives only on a track with an accepted detection at most this old, s
    #: (the speed falls to 0 from half of it: 0.25-0.5 s, 4-7 frames at 15 Hz)
    max_track_age: float = 0.5
    #: ... and whose position is known to this standard deviation (worst direction), m: 1 m is
    #: about twice the camera's depth noise at its 15 m range (the speed falls to 0 from 0.5 m)
    max_sigma_pos: float = 1.0
    #: ... and whose estimated bearing is at most this, rad: beyond it the robot stands and
    #: turns towards the person. The closed loop narrows it to what its camera keeps in
    #: view (camera.view_limit: pan limit + half the field of view - one frame's turn at
    #: omega_max; pi for the default camera, which sees all round)
    view_limit: float = np.pi
    #: the base's linear acceleration limit, m/s^2, both ways (inf: none); see ``scenarios.ROBOT_LIMITS``
    a_max: float = np.inf
    #: the base's angular acceleration limit, rad/s^2, both ways (inf: none)
    alpha_max: float = np.inf
    #: whether the robot may drive backwards (v < 0)
    allow_reverse: bool = True
    #: the fastest a person may close on the robot beyond their estimated velocity while
    #: unseen, m/s (a brisk walk): the brake limit acts on the clearance such a person
    #: may have left after track_age - unseen_after s unseen (generated ``unseen_clearance``)
    v_person_max: float = 2.0
    #: the nominal interval between detections, which the estimate's error covers, s.
    #: The closed loop narrows it to its camera's (camera.detection_interval: one frame
    #: period and the latency, 1/15 s for the default 15 Hz camera)
    unseen_after: float = 0.1
    #: the rate at which a person's turn is predicted to fade, 1/s: > 0 selects the policy's
    #: variant ``prediction="fade"`` (:attr:`policy_prediction`), whose goal is predicted with the
    #: turn rate omega_t exp(-turn_fade t) (generated ``fade_predict``); 0: a turn kept for ever
    #: (the default policy, which builds no spiral). Only with the derived prediction ("target").
    turn_fade: float = 0.0
    #: with the continuous horizon, where the goal cannot be met: near the arrival (the point
    #: within 2 d_stop) the desired heading turns to the goal's line of sight as the speed needed
    #: to meet it rises from (1 - reach_width) v_plan to v_plan, in full beyond (generated
    #: ``out_of_reach_weight``); in (0, 1]
    reach_width: float = 0.1
    #: with the continuous horizon: where the stand-off point is within sight_radius of the
    #: robot, its line of sight is the desired heading (in reach or not), the weight falling to
    #: 0 at 2 sight_radius (generated ``arrival_sight_weight``), m: the robot drives onto the
    #: point rather than turning on the spot to arrive with the walking direction's heading,
    #: and the final turn faces the person; 0 (the default) turns it off
    sight_radius: float = 0.0

    def __post_init__(self):
        check.number("beta", self.beta, low=-np.pi, high=np.pi)
        check.integer("horizon", self.horizon, low=0)
        check.choice("predict", self.predict, (True, False))
        check.choice("horizon_mode", self.horizon_mode, _policy.HORIZONS)
        check.choice("goal", self.goal, _policy.GOALS)
        check.positive("v_plan", self.v_plan)
        check.number("tau_max", self.tau_max, low=0.0)
        check.positive("T", self.T)
        for name in ("k1", "k2", "v_max", "omega_max", "d_stop"):
            check.positive(name, getattr(self, name))
        check.positive("brake", self.brake)
        if not self.brake * self.T < 1.0:  # one step of the brake limit must not overshoot d_stop
            raise ValueError(f"brake T must be < 1 (brake {self.brake:g} 1/s, T {self.T:g} s give "
                             f"{self.brake * self.T:g}): brake must be < 1/T = {1.0 / self.T:g} 1/s "
                             f"or T < 1/brake = {1.0 / self.brake:g} s")
        check.number("e_switch", self.e_switch, low=0.0)
        check.number("stop_margin", self.stop_margin, low=0.0)
        # > 0: the walking direction's weight rises over [v_walk_min, 2 v_walk_min] (a
        # standing person would otherwise be given the walking direction of a zero velocity)
        check.positive("v_walk_min", self.v_walk_min)
        check.choice("labels", self.labels, _policy.LABELS)
        check.choice("prediction", self.prediction, ("target", "paper"))
        check.positive("max_track_age", self.max_track_age)
        check.positive("max_sigma_pos", self.max_sigma_pos)
        check.number("view_limit", self.view_limit, low=0.0, high=np.pi, low_open=True)
        for name in ("a_max", "alpha_max"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float, np.floating, np.integer)) and not isinstance(value, bool)
                    and value > 0):  # inf allowed: no limit
                raise ValueError(f"{name} must be a number > 0 (inf for no limit), got {value!r}")
        check.choice("allow_reverse", self.allow_reverse, (True, False))
        check.number("v_person_max", self.v_person_max, low=0.0)
        check.number("unseen_after", self.unseen_after, low=0.0)
        check.number("reach_width", self.reach_width, low=0.0, high=1.0, low_open=True)
        check.number("sight_radius", self.sight_radius, low=0.0, high=MAX_SIGHT_RADIUS)
        check.number("turn_fade", self.turn_fade, low=0.0, high=MAX_TURN_FADE)
        if self.turn_fade > 0 and self.prediction != "target":
            raise ValueError(f"turn_fade must be 0 with prediction {self.prediction!r} (a fading turn is "
                             f"predicted by the derived prediction, 'target'), got {self.turn_fade!r}")

    @property
    def policy_prediction(self):
        """The policy's ``prediction`` variant (``policy.PREDICTIONS``): ``prediction``, or
        ``"fade"`` where ``turn_fade`` > 0, chosen when the policy is built."""
        return "fade" if self.turn_fade > 0 else self.prediction

    @property
    def tau(self):
        """The fixed prediction horizon n T, in seconds (0 without prediction)."""
        return self.horizon * self.T if self.predict else 0.0

    def replace(self, **changes):
        return replace(self, **changes)

    def as_dict(self):
        return asdict(self)


class Command(NamedTuple):
    """One control step: the commands and what they were computed from."""

    v: float  #: linear velocity, m/s
    omega: float  #: angular velocity, rad/s
    mode: str  #: "approach" (eq. 14), "settle" (switch law near the goal), "stop" or "reacquire" (no usable track)
    e: float  #: distance to the predicted goal, eq. (10), m
    alpha: float  #: bearing of the goal, rad
    theta_e: float  #: alpha - sigma, rad
    sigma: float  #: desired heading relative to the current one, eq. (12), rad
    vt_norm: float  #: target speed, m/s
    distance: float  #: distance to the person now, m
    bearing: float  #: bearing of the person now, rad
    saturation: float  #: the common factor lambda in (0, 1] applied to (v, omega)
    horizon: float  #: the prediction horizon used, s


#: ``reacquire_bearing`` when no track was ever confirmed (beyond +-pi: the re-acquire
#: turn then aims at the estimate's bearing); ekf.NO_TRACK.
NO_BEARING = 1e9
#: The track where a caller gives none, and perfect sensing's: fresh, confirmed, exact,
#: with no re-acquire aim (the policy's ``TRACK`` and ``AIM`` inputs, by name).
FRESH_TRACK = {"track_age": 0.0, "track_confirmed": 1.0, "sigma_pos": 0.0, "sigma_r": 0.0, "sigma_c": 0.0,
               "reacquire_bearing": NO_BEARING}
#: The largest |xi1|, |xi2| the controller takes, m: far beyond any camera's range, far
#: below where squares of positions overflow.
MAX_POSITION = 1e4
#: The largest |vtx_R|, |vty_R| the controller takes, m/s: twice a sprinter's speed.
MAX_SPEED = 20.0
#: The largest |omega_t| the controller takes, rad/s: a person spinning on the spot.
MAX_TURN_RATE = 10.0


@dataclass
class InterceptionController:
    """The prediction-based interception controller for a robot's control loop.

    Give it the relative target estimate each sample; it returns the command.
    Per call: the prediction (8), the error coordinates (10)-(12), the law
    (14), the switch law when the goal is within ``e_switch``, the safety
    stop (v = 0 and turn to face the person once the person is within
    ``d_stop + stop_margin + e_switch`` plus one sample of travel at
    ``v_max``), a speed limit ``brake (distance - d_stop)`` near the person,
    and saturation of (v, omega) by one common factor, which keeps
    V_dot <= 0 and leaves the path unchanged.

    The track's state comes with the estimate (keyword arguments; by default
    a fresh confirmed track, as with perfect sensing): the robot drives only on
    a confirmed track whose last accepted detection is at most
    ``max_track_age`` old, whose position is known to ``max_sigma_pos`` and
    whose bearing is within ``view_limit``; otherwise it stands and turns
    towards the estimated bearing (mode ``"reacquire"``). See
    :func:`~interception.control.policy.policy`.

    With a deceleration limit that binds within one sample (``a_max T < v_max``) the
    robot cannot halt at once: near the person its speed is at most the one from which
    braking at ``a_max`` stands outside d_stop, planned on the estimated clearance less
    3 ``sigma_r`` (at least ``stop_margin``) against the person's estimated speed towards
    the robot plus 2.2 ``sigma_c``: the track's standard deviations of the distance and of
    that speed along the line of sight (``TargetEKF.track`` gives them). Without such a
    limit neither changes any command.

    Examples
    --------
    >>> ctrl = InterceptionController(ControllerConfig(beta=0.0))
    >>> cmd = ctrl(xi1=6.0, xi2=3.0, vtx_R=0.0, vty_R=-1.2)
    >>> cmd.mode, round(cmd.v, 3), round(cmd.omega, 3)
    ('approach', 1.0, -0.876)
    >>> cmd = ctrl(6.0, 3.0, 0.0, -1.2, track_age=0.8)  # no detection for 0.8 s
    >>> cmd.mode, cmd.v
    ('reacquire', 0.0)
    """

    config: ControllerConfig = field(default_factory=ControllerConfig)
    _last: tuple = (0.0, 0.0)
    _stopped: bool = False
    #: where the policy is evaluated: ``"vm"``, casadi's virtual machine; ``"compiled"`` (or
    #: ``"auto"``: when a C compiler works), compiled to C once and cached on disk
    #: (:func:`~interception.build.compiled`), the same operations, several times faster
    engine: str = "vm"

    def __post_init__(self):
        c = self.config
        self._function = _policy.policy(c.labels, c.policy_prediction, c.goal, c.horizon_mode)
        self._parameters = [c.beta, c.tau, c.k1, c.k2, c.v_max, c.omega_max, c.d_stop,
                            c.e_switch, c.v_walk_min, c.T, c.v_plan, c.tau_max if c.predict else 0.0, c.brake, c.stop_margin,
                            c.max_track_age, c.max_sigma_pos, c.view_limit, _limit(c.a_max), _limit(c.alpha_max),
                            float(bool(c.allow_reverse)), c.v_person_max, c.unseen_after, c.turn_fade,
                            c.reach_width, c.sight_radius]
        after = len(_policy.AIM) + len(_policy.TURN)
        self._fast = _Buffered(self._function, tail=self._parameters, after=after, engine=self.engine)
        # omega_t = 0 (a straight walker, the constant-velocity filter's case): the policy's goal is
        # eq. (8)'s exactly, and its arc (nine tenths of the instructions) need not be evaluated
        straight = _policy.policy(c.labels, c.policy_prediction, c.goal, c.horizon_mode, turning=False)
        self._straight = _Buffered(straight, tail=self._parameters, after=after, engine=self.engine)

    @property
    def parameters(self):
        """The policy's numeric inputs for this configuration, in the order of ``policy.PARAMETERS``."""
        return tuple(self._parameters)

    def reset(self):
        """Start a new interception: release the latched stop and forget the
        previous command (used only by the paper's prediction)."""
        self._last = (0.0, 0.0)
        self._stopped = False

    def __call__(self, xi1, xi2, vtx_R, vty_R, track_age=FRESH_TRACK["track_age"],
                 track_confirmed=FRESH_TRACK["track_confirmed"], sigma_pos=FRESH_TRACK["sigma_pos"],
                 reacquire_bearing=FRESH_TRACK["reacquire_bearing"], omega_t=0.0, sigma_r=FRESH_TRACK["sigma_r"],
                 sigma_c=FRESH_TRACK["sigma_c"]):
        """The command for the target at (xi1, xi2) m moving at (vtx_R, vty_R) m/s in F_R.

        ``track_age`` (s since the last accepted detection, >= 0), ``track_confirmed``,
        ``sigma_pos`` (m, >= 0), ``sigma_r`` (m, >= 0) and ``sigma_c`` (m/s, >= 0; the
        standard deviations of the estimated distance and of the person's estimated speed
        towards the robot along the line of sight, generated ``line_of_sight_deviation``,
        which the braking plan allows for where ``a_max`` binds) and ``reacquire_bearing`` (rad in F_R, where the
        re-acquire turn aims: a fresh track's bearing, else the last confirmed one;
        beyond +-pi: none, the estimate's) describe the track, as
        :meth:`~interception.estimation.ekf.TargetEKF.track` gives them; the defaults are a fresh confirmed track
        (``FRESH_TRACK``).
        ``omega_t``: the person's estimated turn rate, rad/s (|omega_t| <= ``MAX_TURN_RATE``), as
        a turning walker's filter gives it (``imm.TrackedIMM``); 0, the default,
        predicts straight (eq. 8).

        Raises
        ------
        ValueError
            An input outside its physical range: ``|xi1|, |xi2| <= MAX_POSITION``
            (1e4 m) and ``|vtx_R|, |vty_R| <= MAX_SPEED`` (20 m/s), each finite.
            Within them the command is finite.
        """
        try:  # the plain case in one test; anything else through the checks that name it
            x = (float(xi1), float(xi2), float(vtx_R), float(vty_R), float(track_age), float(sigma_pos),
                 float(reacquire_bearing), float(omega_t), float(sigma_r), float(sigma_c))
        except (TypeError, ValueError):
            x = None
        if x is None or not (abs(x[0]) <= MAX_POSITION and abs(x[1]) <= MAX_POSITION and abs(x[2]) <= MAX_SPEED
                             and abs(x[3]) <= MAX_SPEED and 0.0 <= x[4] < math.inf and 0.0 <= x[5] < math.inf
                             and abs(x[6]) < math.inf and abs(x[7]) <= MAX_TURN_RATE
                             and 0.0 <= x[8] < math.inf and 0.0 <= x[9] < math.inf):
            x = self._checked(xi1, xi2, vtx_R, vty_R, track_age, sigma_pos, reacquire_bearing, omega_t, sigma_r,
                              sigma_c)
        last = self._last
        fast = self._straight if x[7] == 0.0 else self._fast
        # the inputs written in place, the parameters being there already (_Buffered.__call__, inline)
        fast.pack(fast.bytes, 0, x[0], x[1], x[2], x[3], last[0], last[1], float(self._stopped), x[4],
                  float(bool(track_confirmed)), x[5], x[8], x[9], x[6], x[7])
        fast.evaluate()
        out = fast.res.tolist()
        self._last = (out[0], out[1])
        self._stopped = out[2] == _policy.STOP
        out[2] = _MODES[int(out[2])]
        return _command(out)

    @staticmethod
    def _checked(xi1, xi2, vtx_R, vty_R, track_age, sigma_pos, reacquire_bearing, omega_t, sigma_r=0.0,
                 sigma_c=0.0):
        """The inputs as floats, or the ValueError that names the first one out of its range."""
        state = [_bounded(n, x, b, unit) for n, x, b, unit in (
            ("xi1", xi1, MAX_POSITION, "m"), ("xi2", xi2, MAX_POSITION, "m"),
            ("vtx_R", vtx_R, MAX_SPEED, "m/s"), ("vty_R", vty_R, MAX_SPEED, "m/s"))]
        age, sigma = check.number("track_age", track_age, low=0.0), check.number("sigma_pos", sigma_pos, low=0.0)
        aim = check.number("reacquire_bearing", reacquire_bearing)
        deviations = (check.number("sigma_r", sigma_r, low=0.0), check.number("sigma_c", sigma_c, low=0.0))
        return (*state, age, sigma, aim, _bounded("omega_t", omega_t, MAX_TURN_RATE, "rad/s"), *deviations)


_MODES = _policy.MODES
#: A Command from its fields in a list (tuple.__new__: no keyword handling).
_command = functools.partial(tuple.__new__, Command)

#: An acceleration limit of inf (none) as the policy's finite input, m/s^2 or rad/s^2: it changes
#: a command by 2e7 m/s per 20 ms sample, never a constraint.
NO_LIMIT = 1e9


def _limit(value):
    return NO_LIMIT if value > NO_LIMIT else float(value)


def _bounded(name, value, bound, unit):
    """``value`` as a float, or a ValueError naming ``name`` and its range ``|name| <= bound``."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = float("nan")
    if not abs(x) <= bound:  # also nan
        raise ValueError(f"{name} must be a finite number with |{name}| <= {bound:g} {unit}, got {value!r}")
    return x


@functools.lru_cache(maxsize=64)
def _vector(function, order=None):
    """``function`` (scalar inputs and outputs) with all inputs in one vector, in
    ``order`` (input indices; None: as they are), and all outputs in one. The
    outputs' common subexpressions are evaluated once (``casadi.cse``): the
    same operations on the same operands, so the same numbers, in a third of the
    instructions of the policy (whose turning goal repeats its straight one)."""
    order = range(function.n_in()) if order is None else order
    x = ca.SX.sym("x", function.n_in())
    args = [None] * function.n_in()
    for j, i in enumerate(order):
        args[i] = x[j]
    return ca.Function(f"{function.name()}_vector", [x], [ca.cse(ca.vertcat(*function.call(args)))])


class _Buffered:
    """A casadi Function of scalars called through one vector argument and
    casadi's ``FunctionBuffer``, in place on numpy arrays: casadi converts each
    argument of a plain call (about 3 us apiece), which for the policy's 21
    scalar inputs costs ten times the evaluation. ``tail``: the values of the
    last inputs (the parameters), set once; ``after``: how many inputs follow
    them (given with each call, after the head). The vector holds the inputs
    given with each call first, the tail after them, so that a call writes
    them in one ``struct.pack_into`` (a third of numpy's indexed assignment)."""

    def __init__(self, function, tail=(), after=0, engine="vm"):
        n = function.n_in()
        head = n - len(tail) - after
        free = (*range(head), *range(head + len(tail), n))
        vector = _compiled_vector(function, (*free, *range(head, head + len(tail))), engine)
        self._args, self._res = np.zeros(vector.nnz_in(0)), np.zeros(function.n_out())
        self._args[len(free):n] = tail
        self.pack = struct.Struct(f"={len(free)}d").pack_into
        self.bytes = memoryview(self._args).cast("B")
        self._buffer, self.evaluate = vector.buffer()
        self._buffer.set_arg(0, memoryview(self._args))
        self._buffer.set_res(0, memoryview(self._res))
        self.res = self._res

    def __call__(self, *free):
        """The outputs (a list of floats) for the inputs other than the tail, in ``function``'s order."""
        self.pack(self.bytes, 0, *free)
        self.evaluate()
        return self._res.tolist()


@functools.lru_cache(maxsize=64)
def _compiled_vector(function, order, engine):
    """:func:`_vector` of ``function`` (inputs in ``order``), evaluated by
    ``engine`` (:func:`~interception.build.compiled`)."""
    from interception import build

    return build.compiled(_vector(function, order), engine)
