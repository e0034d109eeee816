"""An interacting-multiple-model (IMM) estimator of a person who may turn.

Two or three models of the person on one state, x = [v_tx^R, v_ty^R, xi1, xi2,
omega_t] (the state of eq. (7) with the person's turn rate):

* ``"cv"``: the derived eq. (7), constant world velocity (a person who walks
  straight), the turn rate carried unchanged and unused (so that mixing keeps
  what is known of it);
* ``"ct"``: the coordinated turn of ``derivations/turning.py``, its world
  velocity turning at omega_t, with a random walk of the turn rate ``q_turn``;
* ``"st"`` (with ``models=("cv", "ct", "st")``): a steady turn, the same
  coordinated turn with a small random walk of the turn rate (``q_turn_st``)
  and a small white acceleration (``q_st``): a person who keeps turning at one
  rate, whom the straight model's white acceleration can no longer follow as
  well as this model does, so that its probability says that the person turns.

The straight and the turning model have the same white world acceleration
(``q_cv``, ``q_ct``).

Both are ``filterpy.kalman.ExtendedKalmanFilter``\\ s whose propagation and
measurement are the generated functions (as in ``TargetEKF``), mixed by
filterpy's ``IMMEstimator``. filterpy mixes the filters' x and P, which is why
both models share the 5-dimensional state; it calls ``predict(u)`` and
``update(z)`` with no other arguments, which is why each filter carries its
measurement model. Three things are added around it:

* the model transition matrix follows the step: the mean time a person keeps
  walking straight (``sojourn_cv``), turning (``sojourn_ct``) or turning
  steadily (``sojourn_st``) gives p_stay = exp(-T / sojourn) for a step of T
  seconds, the rest shared equally by the other models;
* a step without an accepted detection keeps the predicted mode
  probabilities (filterpy would reuse the last posterior ones);
* the gate, track loss and initialisation are ``TargetEKF``'s (the
  :class:`~interception.estimation.ekf.FilterConfig`), applied to the mixture: the NIS
  of the detection against the combined prediction.

With the single model ``("ct",)`` it is the turning walker's EKF alone, with
the same gate and track management. The gate takes the model that explains
a detection best (:meth:`TurningIMM.gate_innovation`).

References: Bar-Shalom, Li and Kirubarajan, *Estimation with Applications to
Tracking and Navigation*, Wiley 2001, ch. 11 (the IMM, the coordinated turn).
"""

import math
from dataclasses import asdict, dataclass, field, replace

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter, IMMEstimator

from interception.estimation import ekf_step
from interception.estimation import turning
from interception import generated as G
from interception import validation as check
from interception.estimation.ekf import NO_TRACK, FilterConfig, TrackMemory, Update, covariance, detected_position, matrix

STATE = ("vtx_R", "vty_R", "xi1", "xi2", "omega_t")
#: The models each IMM sensing model (``EstimationConfig.model``) mixes.
MODEL_SETS = {"ct": ("ct",), "imm": ("cv", "ct"), "imm3": ("cv", "ct", "st")}


@dataclass(frozen=True)
class IMMConfig:
    """Parameters of :class:`TurningIMM`, checked on construction.

    The noise intensities and mode times were chosen on the ETH "Hotel"
    recording (prediction error over 4.8 s) and checked on UCY "Zara01";
    see the book's chapter on people who turn.
    """

    #: The gate, track loss, initialisation and camera noise (its ``q`` is not used).
    filter: FilterConfig = field(default_factory=FilterConfig)
    #: the models mixed (``MODEL_SETS``): ("cv", "ct"), ("cv", "ct", "st") with the steady turn,
    #: or ("ct",) for the turning walker's EKF alone
    models: tuple = ("cv", "ct")
    #: White world acceleration of the straight model, m^2/s^3 (per axis). The same as
    #: the turning model's, so that the two differ by the turn alone and the model
    #: probabilities say whether the person turns, not how erratic they are.
    q_cv: float = 0.05
    q_ct: float = 0.05  #: white world acceleration of the turning model, m^2/s^3 (per axis)
    q_turn: float = 0.005  #: random walk of the turn rate, rad^2/s^3: 0.07 rad/s drift in 1 s
    sojourn_cv: float = 5.0  #: mean time a person keeps walking straight, s
    sojourn_ct: float = 3.0  #: mean time a person keeps turning, s
    mu_ct: float = 0.1  #: probability of the turning model at the first detection
    #: Initial turn-rate standard deviation, rad/s: that of the recorded people (0.15-0.17
    #: rad/s over 1.2 s on both scenes; 90 % turn slower than 0.24 rad/s).
    sigma_turn0: float = 0.15
    #: The steady turn (models ("cv", "ct", "st")): its white world acceleration, m^2/s^3
    #: (per axis), less than the others', so that it explains a steady turn better than
    #: the straight model's white acceleration does.
    q_st: float = 0.02
    q_turn_st: float = 2e-4  #: its random walk of the turn rate, rad^2/s^3: 0.014 rad/s drift in 1 s
    #: Mean time a person keeps walking steadily (straight or on one turn), s. Long, so that the
    #: steady turn's small covariance is little mixed into the others': with 5 s the turning
    #: model could not follow a sharp U-turn (8 track losses in 20 runs, against 4).
    sojourn_st: float = 60.0
    mu_st: float = 0.1  #: probability of the steady turn at the first detection

    def __post_init__(self):
        if not isinstance(self.filter, FilterConfig):
            raise ValueError(f"filter must be a FilterConfig, got {self.filter!r}")
        if tuple(self.models) not in MODEL_SETS.values():
            raise ValueError(f"models must be one of {', '.join(map(str, MODEL_SETS.values()))}, got {self.models!r}")
        object.__setattr__(self, "models", tuple(self.models))
        for name in ("q_cv", "q_ct", "q_turn", "q_st", "q_turn_st"):
            check.number(name, getattr(self, name), low=0.0)
        for name in ("sojourn_cv", "sojourn_ct", "sojourn_st", "sigma_turn0"):
            check.positive(name, getattr(self, name))
        check.number("mu_ct", self.mu_ct, low=0.0, high=1.0, low_open=True, high_open=True)
        check.number("mu_st", self.mu_st, low=0.0, high=1.0, low_open=True, high_open=True)
        if "st" in self.models and self.mu_ct + self.mu_st >= 1:
            raise ValueError(f"mu_ct + mu_st must be < 1 (the straight model's initial probability is the rest), "
                             f"got {self.mu_ct!r} + {self.mu_st!r}")

    def initial_mu(self):
        """The model probabilities at the first detection, in the order of ``models``."""
        if self.models == ("cv", "ct"):
            return np.array([1 - self.mu_ct, self.mu_ct])
        return np.array([1 - self.mu_ct - self.mu_st, self.mu_ct, self.mu_st])

    def transition(self, T):
        """The model transition matrix for a step of T seconds (row i: from ``models[i]``):
        p_stay = exp(-T / sojourn) on the diagonal, the rest shared equally by the other models."""
        n = len(self.models)
        stay = [math.exp(-T / getattr(self, f"sojourn_{m}")) for m in self.models]
        return np.array([[stay[i] if i == j else (1 - stay[i]) / (n - 1) for j in range(n)] for i in range(n)])

    def replace(self, **changes):
        return replace(self, **changes)

    def as_dict(self):
        return asdict(self)


class _ModelFilter(ExtendedKalmanFilter):
    """filterpy's EKF on the 5-state with one model's generated propagation and
    measurement, so that ``predict(u)`` and ``update(z)`` need nothing else."""

    def __init__(self, model, q, q_turn, measurement):
        super().__init__(dim_x=5, dim_z=2)
        self.model = model
        self._q, self._q_turn = q, q_turn
        # the steady turn is the coordinated turn with its own noises
        self._propagate = ekf_step.NumpyFunction(turning.predict_function("cv" if model == "cv" else "ct"))
        self._innovate = ekf_step.NumpyFunction(turning.innovation_function(measurement))
        self.noise = None  #: the measurement's noise argument: (sigma_d0, c_d, sigma_b) or R
        self._x_next = None

    def predict_x(self, u=0):
        self.x = self._x_next

    def predict(self, u=None):
        v, omega, T = u
        self._x_next, self.F, self.Q = self._propagate(self.x, v, omega, T, self._q, self._q_turn)
        super().predict()
        self.P = (self.P + self.P.T) / 2

    def innovation(self, z):
        """(h, H, R, y) at this filter's state."""
        return self._innovate(self.x, z, self.noise)

    def update(self, z):
        h, H, R, y = self.innovation(z)
        super().update(z.reshape(2, 1), lambda _x: H, lambda _x: h, R=R, residual=lambda _z, _h: y)
        self.P = (self.P + self.P.T) / 2


class TurningIMM:
    """The IMM of the constant-velocity and the turning walker, in F_R.

    The interface is :class:`~interception.estimation.ekf.TargetEKF`'s: ``predict(v,
    omega, T)``, ``update(z)`` returning an :class:`~interception.estimation.ekf.Update`,
    ``x``, ``P``, ``estimate()``, ``lost``; and ``mu``, the model
    probabilities, and :meth:`predict_position`, the prediction along each
    model mixed by them.

    Examples
    --------
    >>> imm = TurningIMM(IMMConfig(filter=FilterConfig(measurement="cartesian")))
    >>> imm.update([4.0, 1.0]).status
    'initialised'
    >>> imm.predict(0.0, 0.0, 0.4)
    >>> imm.update([4.4, 1.0]).status
    'accepted'
    >>> [round(float(m), 2) for m in imm.mu]  # [cv, ct]
    [0.84, 0.16]
    """

    def __init__(self, config=None):
        self.config = config or IMMConfig()
        c, f = self.config, self.config.filter
        q = {"cv": (c.q_cv, c.q_turn), "ct": (c.q_ct, c.q_turn), "st": (c.q_st, c.q_turn_st)}
        self.filters = [_ModelFilter(m, *q[m], f.measurement) for m in c.models]
        self._innovate = ekf_step.NumpyFunction(turning.innovation_function(f.measurement))
        self._R_default = f.sigma_position ** 2 * np.eye(2)
        self._gate = f.gate
        self.reset()

    # ------------------------------------------------------------ state
    def reset(self):
        """Forget the track."""
        self.initialised = False
        self.since_accepted = 0.0
        self.rejections = 0
        self._imm = None

    @property
    def mu(self):
        """The model probabilities, in the order of ``config.models``."""
        return self._imm.mu.copy() if self._imm is not None else np.array([1.0])

    @property
    def x(self):
        """The combined estimate [v_tx^R, v_ty^R, xi1, xi2, omega_t] (a copy)."""
        return (self._imm.x if self._imm is not None else self.filters[0].x)[:, 0].copy()

    @property
    def P(self):
        """The combined covariance (a copy)."""
        return (self._imm.P if self._imm is not None else self.filters[0].P).copy()

    @property
    def lost(self):
        f = self.config.filter
        return self.initialised and (self.since_accepted > f.reinit_after or self.rejections >= f.max_rejections)

    def estimate(self):
        """(xi1, xi2, vtx_R, vty_R): the combined estimate in the controller's order."""
        vx, vy, x1, x2, _ = self.x
        return (float(x1), float(x2), float(vx), float(vy))

    def predict_position(self, tau):
        """The person's position after tau seconds in the current F_R: each model's
        prediction (straight, or along the arc) mixed by the model probabilities."""
        tau = check.number("tau", tau, low=0.0)
        out = np.zeros(2)
        for f, m in zip(self.filters, self.mu):
            vx, vy, x1, x2, w = f.x[:, 0]
            if f.model == "cv":
                p = [float(o) for o in G.predict_goal(x1, x2, vx, vy, tau)]
            else:
                p = [float(o) for o in G.turn_predict(x1, x2, vx, vy, w, tau)[:2]]
            out += m * np.asarray(p)
        return out

    # ------------------------------------------------------------ filter steps
    def predict(self, v, omega, T):
        """Propagate over T seconds during which the robot applied (v, omega)."""
        v, omega = check.number("v", v), check.number("omega", omega)
        T = check.positive("T", T)
        if not self.initialised:
            return
        if self._imm is None:
            self.filters[0].predict((v, omega, T))
        else:
            imm = self._imm
            imm.M = self.config.transition(T)
            imm._compute_mixing_probabilities()  # with this step's M
            imm.predict((v, omega, T))
            imm.mu = imm.cbar.copy()  # the predicted mode probabilities
            imm._compute_state_estimate()
        self.since_accepted += T

    def innovation(self, z, R=None):
        """(y, S, NIS) of the detection against the combined prediction."""
        z = self._checked_z(z)
        h, H, R_, y = self._innovate(self.x.reshape(5, 1), z, self._noise(R))
        S = H @ self.P @ H.T + R_
        return y, S, float((y.T @ np.linalg.solve(S, y)).item())

    def gate_innovation(self, z, R=None):
        """(y, S, NIS) of the detection against the model that explains it best
        (the smallest NIS): the gate. During a sharp turn the combined prediction
        lags the turning model's, and a gate on it rejects the detections that
        would teach the IMM the turn (Bar-Shalom et al. 2001, sec. 11.6.6)."""
        z = self._checked_z(z)
        noise = self._noise(R)
        best = None
        for flt in self.filters:
            h, H, R_, y = flt._innovate(flt.x, z, noise)
            S = H @ flt.P @ H.T + R_
            nis = float((y.T @ np.linalg.solve(S, y)).item())
            if best is None or nis < best[2]:
                best = (y, S, nis)
        return best

    def update(self, z, R=None):
        """Use one detection z ((depth, bearing) or (xi1, xi2)); None is a miss."""
        if z is None:
            return Update("missed", float("nan"))
        z = self._checked_z(z)
        f = self.config.filter
        if R is not None and f.measurement != "cartesian":
            raise ValueError("R must be None for range-bearing measurements (the noise model gives it)")
        noise = self._noise(R)
        if not self.initialised or self.lost:
            status = "reinitialised" if self.initialised else "initialised"
            self._initialise(z, noise)
            return Update(status, float("nan"))
        _, _, nis = self.innovation(z, R)  # the NIS reported: the combined prediction's
        if self.gate_innovation(z, R)[2] > self._gate:
            self.rejections += 1
            return Update("rejected", nis)
        for flt in self.filters:
            flt.noise = noise
        if self._imm is None:
            self.filters[0].update(z)
        else:
            self._imm.update(z)
        self.since_accepted, self.rejections = 0.0, 0
        return Update("accepted", nis)

    # ------------------------------------------------------------ helpers
    def _checked_z(self, z):
        z = matrix("z", z, (2,))
        if self.config.filter.measurement == "range-bearing" and z[0] <= 0:
            raise ValueError(f"z: the depth z[0] must be > 0, got {z[0]!r}")
        return z

    def _noise(self, R):
        f = self.config.filter
        if f.measurement == "range-bearing":
            return np.array(f.noise)
        return self._R_default if R is None else covariance("R", R, 2)

    def _initialise(self, z, noise):
        c, f = self.config, self.config.filter
        position, P_pos = detected_position(f.measurement, z, f.noise if f.measurement == "range-bearing" else noise)
        P = np.zeros((5, 5))
        P[:2, :2] = f.sigma_velocity0 ** 2 * np.eye(2)
        P[2:4, 2:4] = P_pos
        P[4, 4] = c.sigma_turn0 ** 2
        x = np.concatenate([np.zeros(2), position, [0.0]]).reshape(5, 1)
        for flt in self.filters:
            flt.x, flt.P = x.copy(), P.copy()
        if len(self.filters) > 1:
            self._imm = IMMEstimator(self.filters, c.initial_mu(), c.transition(1.0))
        self.initialised = True
        self.since_accepted, self.rejections = 0.0, 0


#: The estimators of the person's motion a camera's sensing can run (``EstimationConfig.model``):
#: the constant-velocity EKF of eq. (7), the turning walker's EKF alone, the IMM of both, and
#: the IMM of three models (with the steady turn).
SENSING_MODELS = ("cv", "ct", "imm", "imm3")


class TrackedIMM(TrackMemory):
    """:class:`TurningIMM` with :class:`~interception.estimation.ekf.TargetEKF`'s interface
    and track management, for the closed loop's sensing.

    The gate, the clutter test, track loss and confirmation are exactly
    ``TargetEKF``'s (the :class:`~interception.estimation.ekf.FilterConfig`), applied to
    the combined prediction; ``x`` and ``P`` are the combined estimate's first
    four states, eq. (7)'s order. :meth:`track` adds ``omega_t``, the turn rate
    the policy predicts with: those of the turning models (and of the steady
    turn) weighted by their probabilities (the straight model predicts no
    turn), so that an IMM that is not sure the person turns predicts less of a turn.

    Examples
    --------
    >>> from interception.estimation.ekf import FilterConfig
    >>> t = TrackedIMM(IMMConfig(filter=FilterConfig(measurement="cartesian")))
    >>> t.update([4.0, 1.0]).status, t.confirmed
    ('initialised', False)
    >>> sorted(t.track())
    ['omega_t', 'reacquire_bearing', 'sigma_c', 'sigma_pos', 'sigma_r', 'track_age', 'track_confirmed']
    """

    def __init__(self, config=None):
        self.imm = TurningIMM(config)
        self.config = self.imm.config.filter
        self._clutter = self.config.clutter
        self.hits = 0
        self.confirmed_position = None

    def reset(self):
        """Forget the track."""
        self.imm.reset()
        self.hits = 0
        self.confirmed_position = None

    # ------------------------------------------------------------ TargetEKF's interface
    @property
    def initialised(self):
        return self.imm.initialised

    def _since(self):
        return self.imm.since_accepted

    @property
    def x(self):
        """The combined estimate [v_tx^R, v_ty^R, xi1, xi2] (a copy)."""
        return self.imm.x[:4]

    @property
    def P(self):
        """Its covariance (a copy)."""
        return self.imm.P[:4, :4]

    @property
    def omega_t(self):
        """The turn rate to predict with, rad/s: the turning models' times their probabilities."""
        if not self.imm.initialised:
            return 0.0
        total = 0.0
        for f, m in zip(self.imm.filters, self.imm.mu):
            if f.model != "cv":
                total += m * f.x[4, 0]
        return float(total)

    @property
    def lost(self):
        c, i = self.config, self.imm
        tentative_died = self.hits < c.confirm_hits and i.since_accepted > c.confirm_window
        return i.initialised and (i.since_accepted > c.reinit_after or i.rejections >= c.max_rejections
                                  or tentative_died)

    @property
    def has_track(self):
        return self.imm.initialised and not self.lost

    @property
    def confirmed(self):
        c = self.config
        return self.has_track and self.hits >= c.confirm_hits and self.imm.since_accepted <= c.confirm_window

    @property
    def track_age(self):
        return float(self.imm.since_accepted) if self.has_track else NO_TRACK

    @property
    def sigma_pos(self):
        if not self.imm.initialised:
            return NO_TRACK
        P = self.imm.P
        return float(G.position_deviation(P[2, 2], P[2, 3], P[3, 3]))

    @property
    def line_of_sight_deviation(self):
        """(sigma_r, sigma_c) of the combined estimate and covariance (the spread of the models'
        means included): ``ekf_step.line_of_sight_deviation``; ``NO_TRACK`` without a track."""
        if not self.imm.initialised:
            return NO_TRACK, NO_TRACK
        return tuple(float(o) for o in ekf_step.line_of_sight_deviation(self.x, self.P))

    def confirm(self):
        if not self.has_track:
            raise ValueError("confirm: there is no track to confirm (update with a detection first)")
        self.hits = self.config.confirm_hits
        self._keep_confirmed()

    def track(self):
        """The controller's track inputs and the turn rate: ``{"track_age", "track_confirmed",
        "sigma_pos", "sigma_r", "sigma_c", "reacquire_bearing", "omega_t"}``."""
        sigma_r, sigma_c = self.line_of_sight_deviation
        return {"track_age": self.track_age, "track_confirmed": float(self.confirmed), "sigma_pos": self.sigma_pos,
                "sigma_r": sigma_r, "sigma_c": sigma_c, "reacquire_bearing": self.reacquire_bearing,
                "omega_t": self.omega_t if self.has_track else 0.0}

    def estimate(self):
        return self.imm.estimate() if self.imm.initialised else None

    def snapshot(self):
        i = self.imm
        return ([(f.x.copy(), f.P.copy()) for f in i.filters], i._imm, None if i._imm is None else i._imm.mu.copy(),
                i.initialised, i.since_accepted, i.rejections, self.hits, self.confirmed_position)

    def restore(self, snapshot):
        filters, imm, mu, initialised, since, rejections, hits, self.confirmed_position = snapshot
        i = self.imm
        for f, (x, P) in zip(i.filters, filters):
            f.x, f.P = x.copy(), P.copy()
        i._imm = imm
        if imm is not None:
            imm.mu = mu.copy()
            imm._compute_state_estimate()
        i.initialised, i.since_accepted, i.rejections, self.hits = initialised, since, rejections, hits

    def predict(self, v, omega, T):
        self.imm.predict(v, omega, T)
        self._move_confirmed(v, omega, T)

    def update(self, z, R=None):
        """One detection, as :meth:`~interception.estimation.ekf.TargetEKF.update`: the gate and the
        clutter test on the combined prediction, then the IMM's update."""
        if z is None:
            return Update("missed", float("nan"))
        i, c = self.imm, self.config
        z = i._checked_z(z)
        if R is not None and c.measurement != "cartesian":
            raise ValueError("R must be None for range-bearing measurements (the noise model gives it)")
        if not i.initialised or self.lost:
            status = "reinitialised" if i.initialised else "initialised"
            i._initialise(z, i._noise(R))
            self.hits = 1
            self._keep_confirmed()
            return Update(status, float("nan"))
        _, _, nis = i.innovation(z, R)
        _, S, best = i.gate_innovation(z, R)
        bound = self._clutter + (2 * np.log(max(np.hypot(*z), 1e-3)) if c.measurement == "cartesian" else 0.0)
        if best > c.gate or best + np.log(np.linalg.det(S)) > bound:
            i.rejections += 1
            return Update("rejected", nis)
        since = i.since_accepted
        result = i.update(z, R)
        self.hits = 1 if since > c.confirm_window else min(self.hits + 1, c.confirm_hits)
        self._keep_confirmed()
        return result
