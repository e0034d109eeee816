"""The target filter: an extended Kalman filter on the state of eq. (7).

State x = [v_tx^R, v_ty^R, xi1, xi2]: the person's velocity and position in
the robot frame F_R. Built on ``filterpy.kalman.ExtendedKalmanFilter``, whose
``predict()`` is linear only: the state is propagated through the generated
exact step of eq. (7) (derived, or the paper's, selectable) and filterpy is
given the generated Jacobian F and process noise Q; the update is filterpy's
(Joseph form) with the generated measurement model, its Jacobian and, for
range and bearing, a residual that wraps the bearing.

Robustness, as a detector needs it:

* missed detection: predict only (``update(None)``);
* gate: a detection whose normalised innovation squared (NIS) exceeds the
  chi-square quantile at ``gate_probability`` (0.99 by default, 9.21 for two
  degrees of freedom) is rejected as an outlier;
* clutter: a detection inside the gate is accepted only if it is more
  likely the person's than a false detection's, ``p_detect N(y; 0, S) >
  clutter_density`` (the likelihood ratio of the sequential track score, one
  detection at a time): when S has grown during a gap, the gate no longer
  admits what the camera reports by chance (the camera's false detections
  are uniform over its field of view and range, ``clutter_density`` per
  frame per m rad);
* confirmation, M of N: a track started by one detection is *tentative*; it
  is *confirmed* once ``confirm_hits`` (M = 3) detections have been accepted
  with no gap longer than ``confirm_window`` (0.5 s, N = 7 frames at 15 Hz)
  between them, and stays confirmed while detections keep coming within
  ``confirm_window``. A confirmed track that coasts longer loses its
  confirmation and must earn it again. A tentative track that gets no
  detection within ``confirm_window`` dies. Only a confirmed track should
  drive anything (:attr:`TargetEKF.confirmed`, :attr:`TargetEKF.track_age`,
  :attr:`TargetEKF.sigma_pos`, :attr:`TargetEKF.sigma_r` and :attr:`TargetEKF.sigma_c` are the
  controller's track inputs);
* loss: after ``reinit_after`` seconds without an accepted detection, or
  ``max_rejections`` (3) rejections in a row (the person did something the
  model did not expect: stopped, turned), or a tentative track's death, the
  track is lost and the next detection starts a new tentative track from it;
* initialisation from a detection: position from the measurement with its
  covariance, velocity 0 with standard deviation ``sigma_velocity0`` per axis
  (a walker's 1-1.5 m/s lies within 1.5 sigma); the next detections then fix
  the velocity. Before the first detection there is no track:
  :meth:`TargetEKF.estimate` returns None;
* P is symmetrised after every step (the Joseph form keeps it positive
  definite); any input that would spoil the state is refused with a
  ValueError naming it, before anything changes.
"""

import math
from dataclasses import asdict, dataclass, replace
from typing import NamedTuple

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter
from scipy.stats import chi2

from interception.estimation import ekf_step
from interception import build
from interception import generated as G
from interception import validation as check

STATE = ("vtx_R", "vty_R", "xi1", "xi2")
#: Where a fused step's report (``ekf_step.FUSED_INFO``) holds the update's NIS, acceptance, definiteness.
_NIS, _ACCEPTED, _DEFINITE = (ekf_step.FUSED_INFO.index(n) for n in ("nis", "accepted", "definite"))
#: The track age (s) and position uncertainty (m) reported when there is no track.
NO_TRACK = 1e9


def clutter_bound(p_detect, clutter_density):
    """The bound b of the clutter test ``NIS + ln det S <= b``, i.e.
    ``p_detect N(y; 0, S) >= clutter_density`` with b = 2 ln(p_detect / (2 pi
    clutter_density)); infinite without clutter."""
    if clutter_density == 0:
        return float("inf")
    # as a difference of logarithms: a density near 0 must not overflow the ratio
    return float(2 * (np.log(p_detect) - np.log(2 * np.pi * clutter_density)))


@dataclass(frozen=True)
class FilterConfig:
    """Parameters of :class:`TargetEKF`, checked on construction."""

    process: str = "derived"  #: "derived" eq. (7) (default) or "paper" (velocity constant in F_R)
    measurement: str = "range-bearing"  #: "range-bearing" (the camera's) or "cartesian" (the paper's)
    #: Intensity of the person's white acceleration per axis, m^2/s^3: the velocity
    #: wanders by sqrt(q t), 0.55 m/s in 1 s (people change speed and heading). Chosen
    #: on the closed loop: 0.1 loses weaving walkers, 1.0 makes the velocity noisy.
    q: float = 0.3
    gate_probability: float = 0.99  #: chi-square gate on the NIS
    sigma_velocity0: float = 1.0  #: initial velocity standard deviation per axis, m/s
    reinit_after: float = 3.0  #: a track without an accepted detection for this long is lost, s
    max_rejections: int = 3  #: so many rejected detections in a row lose the track (fast re-initialisation)
    sigma_depth0: float = 0.05  #: depth noise floor, m (range-bearing)
    depth_fraction: float = 0.03  #: depth noise per metre of range (3 %) (range-bearing)
    sigma_bearing: float = 0.01  #: bearing noise, rad (range-bearing)
    sigma_position: float = 0.1  #: default position noise per axis, m (cartesian)
    confirm_hits: int = 3  #: M: accepted detections that confirm a track
    confirm_window: float = 0.5  #: longest gap between the detections of a confirmed track, s
    #: false detections per frame per m of depth per rad of bearing (the default
    #: camera's: 2 % of frames, uniform over 0.5-15 m and 60 deg); 0: no clutter test
    clutter_density: float = 0.02 / (14.5 * np.deg2rad(60.0))
    p_detect: float = 0.95  #: probability that a visible person is detected in a frame

    def __post_init__(self):
        check.choice("process", self.process, ekf_step.PROCESS_MODELS)
        check.choice("measurement", self.measurement, ekf_step.MEASUREMENT_MODELS)
        check.number("q", self.q, low=0.0)
        check.number("gate_probability", self.gate_probability, low=0.0, high=1.0, low_open=True, high_open=True)
        for name in ("sigma_velocity0", "reinit_after", "sigma_bearing", "sigma_position"):
            check.positive(name, getattr(self, name))
        check.number("sigma_depth0", self.sigma_depth0, low=0.0)
        check.number("depth_fraction", self.depth_fraction, low=0.0)
        if self.sigma_depth0 == 0 and self.depth_fraction == 0:
            raise ValueError("sigma_depth0 and depth_fraction must not both be 0 (the depth noise would vanish)")
        check.integer("max_rejections", self.max_rejections, low=1)
        check.integer("confirm_hits", self.confirm_hits, low=1)
        check.positive("confirm_window", self.confirm_window)
        check.number("clutter_density", self.clutter_density, low=0.0)
        check.number("p_detect", self.p_detect, low=0.0, high=1.0, low_open=True)

    @property
    def gate(self):
        """The NIS threshold: the chi-square quantile at gate_probability, 2 degrees of freedom."""
        return float(chi2.ppf(self.gate_probability, 2))

    @property
    def clutter(self):
        """The bound of the clutter test (:func:`clutter_bound`)."""
        return clutter_bound(self.p_detect, self.clutter_density)

    @property
    def noise(self):
        """(sigma_d0, c_d, sigma_b), the range-bearing noise parameters."""
        return (self.sigma_depth0, self.depth_fraction, self.sigma_bearing)

    def replace(self, **changes):
        return replace(self, **changes)

    def as_dict(self):
        return asdict(self)


class Update(NamedTuple):
    """What one call of :meth:`TargetEKF.update` did."""

    status: str  #: "missed", "initialised", "reinitialised", "accepted" or "rejected"
    nis: float  #: NIS of the innovation (nan when the detection was not gated)


def matrix(name, value, shape):
    """``value`` as a float array of ``shape`` with finite entries, or a ValueError."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of numbers of shape {shape}, got {value!r}") from None
    if a.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got shape {a.shape}")
    if not np.isfinite(a).all():
        raise ValueError(f"{name} must be finite (no nan or inf), got {value!r}")
    return a


def covariance(name, value, n):
    """``value`` as an n x n symmetric positive definite matrix, or a ValueError.

    Positive definite here means all eigenvalues > 0 and a condition number
    below 1e12: a covariance closer to singular than that cannot be inverted
    reliably by the filter, and is refused like an indefinite one.
    """
    a = matrix(name, value, (n, n))
    if not np.allclose(a, a.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(a).max())):
        raise ValueError(f"{name} must be symmetric, got {value!r}")
    a = (a + a.T) / 2
    eigenvalues = np.linalg.eigvalsh(a)
    if not eigenvalues[0] > 1e-12 * eigenvalues[-1]:
        raise ValueError(f"{name} must be positive definite (all variances > 0, condition number < 1e12), "
                         f"got {value!r}")
    return a


def detected_position(measurement, z, noise):
    """A detection's position in F_R and its covariance: from (depth, bearing)
    with the noise model ``noise`` = (sigma_depth0, depth_fraction,
    sigma_bearing) through the generated ``range_bearing_position``, or the
    Cartesian detection with its covariance ``noise``."""
    if measurement == "range-bearing":
        var_d, var_b = G.range_bearing_variance(z[0], *noise)
        xi1, xi2, p11, p12, p22 = (float(o) for o in G.range_bearing_position(z[0], z[1], var_d, var_b))
        return np.array([xi1, xi2]), np.array([[p11, p12], [p12, p22]])
    return z, noise

class _Filter(ExtendedKalmanFilter):
    """filterpy's EKF with the nonlinear state propagation supplied per step."""

    x_next = None

    def predict_x(self, u=0):
        self.x = self.x_next


class TrackMemory:
    """Where a track was last confirmed, for the camera and the re-acquire turn.

    ``confirmed_position`` is where the last detection of a confirmed track put
    the person, in F_R: moved with the robot's own motion only (generated
    ``relative_step`` of a point at rest), never with the person's predicted
    walk, so that a stale track points nowhere a coasting prediction went. The
    filter that mixes this in has ``x`` (eq. 7's order), ``initialised``,
    ``has_track``, ``confirmed``, ``config.confirm_window`` and ``_since()``.
    """

    confirmed_position = None

    @property
    def fresh(self):
        """True when there is a track with an accepted detection at most
        ``confirm_window`` ago: its estimate is worth pointing the camera at
        (a confirmed track, or a tentative one that is still alive)."""
        return self.has_track and self._since() <= self.config.confirm_window

    @property
    def bearing(self):
        """The estimate's bearing in F_R, rad (generated ``measure_range_bearing``)."""
        return float(G.measure_range_bearing(*np.ravel(self.x)[:4])[1])

    @property
    def confirmed_bearing(self):
        """The bearing in F_R of ``confirmed_position``, rad; ``NO_TRACK`` before
        any track was confirmed."""
        if self.confirmed_position is None:
            return NO_TRACK
        return float(G.measure_range_bearing(0.0, 0.0, *self.confirmed_position)[1])

    @property
    def reacquire_bearing(self):
        """Where the camera points and the re-acquire turn aims, rad in F_R: the
        estimate's bearing while the track is :attr:`fresh`, else (stale, or
        lost) :attr:`confirmed_bearing`, never a coasting prediction's."""
        if self.fresh or (self.initialised and self.confirmed_position is None):
            return self.bearing
        return self.confirmed_bearing

    def _keep_confirmed(self):
        """After an accepted detection: a confirmed track's position is the last confirmed one."""
        if self.confirmed:
            x = np.ravel(self.x)
            self.confirmed_position = (float(x[2]), float(x[3]))

    def _move_confirmed(self, v, omega, T):
        """The stored position over T s of the robot's motion (v, omega): a point at rest in F_W."""
        if self.confirmed_position is not None:
            self.confirmed_position = tuple(float(o) for o in G.relative_step(0.0, 0.0, *self.confirmed_position,
                                                                              v, omega, T)[2:])


class TargetEKF(TrackMemory):
    """The extended Kalman filter of the person's state in F_R.

    Examples
    --------
    >>> ekf = TargetEKF(FilterConfig(measurement="cartesian"))
    >>> ekf.estimate() is None, ekf.has_track  # no track before the first detection
    (True, False)
    >>> ekf.update([4.0, 1.0]).status
    'initialised'
    >>> ekf.predict(0.5, 0.2, 0.02)
    >>> [round(float(s), 3) for s in ekf.x]  # [vtx_R, vty_R, xi1, xi2]
    [0.0, 0.0, 3.994, 0.984]
    >>> ekf.confirmed  # tentative: one detection of the three that confirm it
    False
    """

    def __init__(self, config=None):
        self.config = config or FilterConfig()
        c = self.config
        fast = ekf_step.NumpyFunction
        self._predict = fast(ekf_step.predict_function(c.process))
        self._measure = fast(ekf_step.measure_function(c.measurement))
        self._innovate = fast(ekf_step.innovation_function(c.measurement))
        self._gate = c.gate
        self._clutter = c.clutter
        self._R_default = c.sigma_position ** 2 * np.eye(2)
        self.reset()

    # ------------------------------------------------------------ state
    def reset(self):
        """Forget the track."""
        self._new_filter()
        self.initialised = False
        self.since_accepted = 0.0  #: time since the last accepted detection, s
        self.rejections = 0  #: rejected detections since the last accepted one
        self.hits = 0  #: accepted detections (at most confirm_hits) with no gap over confirm_window
        #: (xi1, xi2) of the last confirmed detection in F_R, moved with the robot only; None before one
        self.confirmed_position = None

    def _new_filter(self):
        self._kf = _Filter(dim_x=4, dim_z=2)

    @property
    def x(self):
        """The state estimate [v_tx^R, v_ty^R, xi1, xi2] (a copy)."""
        return self._kf.x[:, 0].copy()

    def _since(self):
        return self.since_accepted

    @property
    def P(self):
        """The state covariance (a copy)."""
        return self._kf.P.copy()

    @property
    def lost(self):
        """True when there was a track and it is lost: the next detection starts a new one.
        (False before the first detection: there is nothing to lose; see :attr:`has_track`.)"""
        c = self.config
        tentative_died = self.hits < c.confirm_hits and self.since_accepted > c.confirm_window
        return self.initialised and (self.since_accepted > c.reinit_after or self.rejections >= c.max_rejections
                                     or tentative_died)

    @property
    def has_track(self):
        """True when there is a track (tentative or confirmed) that is not lost."""
        return self.initialised and not self.lost

    @property
    def confirmed(self):
        """True when the track is confirmed: ``confirm_hits`` detections accepted with
        gaps of at most ``confirm_window``, the last one at most ``confirm_window`` ago."""
        c = self.config
        return self.has_track and self.hits >= c.confirm_hits and self.since_accepted <= c.confirm_window

    @property
    def track_age(self):
        """Time since the last accepted detection, s (``NO_TRACK`` without a track)."""
        return float(self.since_accepted) if self.has_track else NO_TRACK

    @property
    def sigma_pos(self):
        """The position's standard deviation along its worst direction (sqrt of the
        largest eigenvalue of P's position block), m; ``NO_TRACK`` before the first detection."""
        if not self.initialised:
            return NO_TRACK
        P = self._kf.P
        return float(G.position_deviation(P[2, 2], P[2, 3], P[3, 3]))

    @property
    def line_of_sight_deviation(self):
        """(sigma_r, sigma_c): the standard deviations of the estimated distance, m, and of
        the person's estimated speed towards the robot, m/s, along the line of sight (the
        generated ``line_of_sight_deviation``, first order in P); ``NO_TRACK`` before the
        first detection."""
        if not self.initialised:
            return NO_TRACK, NO_TRACK
        return tuple(float(o) for o in ekf_step.line_of_sight_deviation(self._kf.x[:, 0], self._kf.P))

    @property
    def sigma_r(self):
        """The estimated distance's standard deviation along the line of sight, m
        (:attr:`line_of_sight_deviation`; at most :attr:`sigma_pos`)."""
        return self.line_of_sight_deviation[0]

    @property
    def sigma_c(self):
        """The standard deviation of the person's estimated speed towards the robot, m/s
        (:attr:`line_of_sight_deviation`)."""
        return self.line_of_sight_deviation[1]

    def confirm(self):
        """Confirm the track now: for a detection known to be the person's, such as
        a detector's lock-on (which is never false), not for what a camera reports."""
        if not self.has_track:
            raise ValueError("confirm: there is no track to confirm (update with a detection first)")
        self.hits = self.config.confirm_hits
        self._keep_confirmed()

    def track(self):
        """The controller's track inputs: ``{"track_age", "track_confirmed", "sigma_pos",
        "sigma_r", "sigma_c", "reacquire_bearing"}`` (the last, where the re-acquire turn aims:
        ``reacquire_bearing``)."""
        sigma_r, sigma_c = self.line_of_sight_deviation
        return {"track_age": self.track_age, "track_confirmed": float(self.confirmed), "sigma_pos": self.sigma_pos,
                "sigma_r": sigma_r, "sigma_c": sigma_c, "reacquire_bearing": self.reacquire_bearing}

    def estimate(self):
        """(xi1, xi2, vtx_R, vty_R): the estimate in the controller's order, or None
        before the first detection (there is no track). A lost or tentative track
        still has an estimate: check :attr:`~TargetEKF.confirmed` and :attr:`~TargetEKF.track_age` before driving on it."""
        if not self.initialised:
            return None
        vx, vy, x1, x2 = self.x
        return (float(x1), float(x2), float(vx), float(vy))

    def set_state(self, x, P):
        """Set the state and covariance (checked: finite, P symmetric positive definite)."""
        x = matrix("x", x, (4,))
        P = covariance("P", P, 4)
        self._kf.x = x.reshape(4, 1).copy()
        self._kf.P = P.copy()
        self.initialised = True
        self.since_accepted, self.rejections, self.hits = 0.0, 0, 1

    def snapshot(self):
        """Everything the filter's future depends on (for replaying late detections)."""
        return (self._kf.x.copy(), self._kf.P.copy(), self.initialised, self.since_accepted, self.rejections,
                self.hits, self.confirmed_position)

    def restore(self, snapshot):
        x, P, self.initialised, self.since_accepted, self.rejections, self.hits, self.confirmed_position = snapshot
        self._kf.x, self._kf.P = x.copy(), P.copy()

    # ------------------------------------------------------------ filter steps
    def predict(self, v, omega, T):
        """Propagate over T seconds during which the robot applied (v, omega)."""
        v, omega = check.number("v", v), check.number("omega", omega)
        T = check.positive("T", T)
        if not self.initialised:
            return
        self._propagate(v, omega, T)
        self.since_accepted += T
        self._move_confirmed(v, omega, T)

    def _propagate(self, v, omega, T):
        """x and P over T: filterpy's predict with the generated step, F and Q."""
        x_next, F, Q = self._predict(self._kf.x, v, omega, T, self.config.q)
        kf = self._kf
        kf.x_next, kf.F, kf.Q = x_next, F, Q
        kf.predict()
        kf.P = (kf.P + kf.P.T) / 2

    def measurement_model(self, R=None):
        """(h, H, R) at the current state; R as given (cartesian) or from the noise model."""
        if self.config.measurement == "range-bearing":
            h, H, R = self._measure(self._kf.x, self.config.noise)
        else:
            h, H, R = self._measure(self._kf.x, self._cartesian_R(R))
        return np.array(h), np.array(H), np.array(R)

    def innovation(self, z, R=None):
        """(y, S, NIS) of the measurement z against the current state."""
        z = self._checked_z(z)
        h, H, R, y, S, nis = self._innovation(z, self._cartesian_R(R) if self.config.measurement == "cartesian"
                                              else None)
        return y, S, nis

    def _innovation(self, z, R):
        """(h, H, R, y, S, NIS) at the current state, from one generated call."""
        noise = self.config.noise if self.config.measurement == "range-bearing" else R
        h, H, R, y = self._innovate(self._kf.x, z, noise)
        S = H @ self._kf.P @ H.T + R
        return h, H, R, y, S, float((y.T @ np.linalg.solve(S, y)).item())

    def update(self, z, R=None):
        """Use one detection z: (depth, bearing) or (xi1, xi2), per the configuration.

        ``z=None`` is a missed detection (nothing changes). ``R`` (2x2, cartesian
        only) is the measurement's covariance; by default sigma_position^2 I.
        Returns an :class:`Update`.
        """
        if z is None:
            return Update("missed", float("nan"))
        z = self._checked_z(z)
        if R is not None and self.config.measurement != "cartesian":
            raise ValueError("R must be None for range-bearing measurements (the noise model gives it)")
        R_given = self._cartesian_R(R) if self.config.measurement == "cartesian" else None
        if not self.initialised or self.lost:
            status = "reinitialised" if self.initialised else "initialised"
            self._initialise(z, R_given)
            self._keep_confirmed()
            return Update(status, float("nan"))
        nis, log_det_S, innovation = self._gated(z, R_given)
        if nis > self._gate or nis + log_det_S > self._clutter_bound(z):
            self.rejections += 1
            return Update("rejected", nis)
        self._correct(z, innovation)
        c = self.config
        self.hits = 1 if self.since_accepted > c.confirm_window else min(self.hits + 1, c.confirm_hits)
        self.since_accepted, self.rejections = 0.0, 0
        self._keep_confirmed()
        return Update("accepted", nis)

    def _gated(self, z, R):
        """(NIS, ln det S, what :meth:`_correct` needs) of z at the current state."""
        h, H, R, y, S, nis = self._innovation(z, R)
        return nis, np.log(np.linalg.det(S)), (h, H, R, y)

    def _correct(self, z, innovation):
        """filterpy's update (Joseph form), symmetrised; refused if P would not be positive definite."""
        h, H, R, y = innovation
        saved = self.snapshot()
        kf = self._kf
        kf.update(z.reshape(2, 1), lambda _x: H, lambda _x: h, R=R, residual=lambda _z, _h: y)
        kf.P = (kf.P + kf.P.T) / 2
        try:
            np.linalg.cholesky(kf.P)
        except np.linalg.LinAlgError:  # cannot happen with R > 0 (Joseph form); never keep such a P
            self.restore(saved)
            raise ValueError("the update would make P indefinite; it was not applied") from None

    # ------------------------------------------------------------ helpers
    def _clutter_bound(self, z):
        """The clutter test's bound in the measurement's space: the clutter density
        is per m rad; per m^2 at depth rho it is smaller by rho (cartesian)."""
        if self.config.measurement == "cartesian":
            return self._clutter + 2 * np.log(max(np.hypot(*z), 1e-3))
        return self._clutter
    def _checked_z(self, z):
        z = matrix("z", z, (2,))
        if self.config.measurement == "range-bearing" and z[0] <= 0:
            raise ValueError(f"z: the depth z[0] must be > 0, got {z[0]!r}")
        return z

    def _cartesian_R(self, R):
        if R is None:
            return self._R_default
        return covariance("R", R, 2)

    def _initialise(self, z, R):
        """Position from the detection, with its covariance; velocity 0 +- sigma_velocity0."""
        c = self.config
        position, P_pos = detected_position(c.measurement, z, c.noise if c.measurement == "range-bearing" else R)
        P = np.zeros((4, 4))
        P[:2, :2] = c.sigma_velocity0 ** 2 * np.eye(2)
        P[2:, 2:] = P_pos
        self.set_state(np.concatenate([np.zeros(2), position]), P)


class _Moments:
    """x (4 x 1) and P (4 x 4) as filterpy's filter has them, kept in one flat
    vector ``flat`` (``ekf_step.FUSED_STATE``: x, P column-major, then ``held``,
    the last confirmed position of TrackMemory) that the generated steps read in
    place; ``flat_x``, ``flat_P`` and ``held`` are views of it; ``holding``:
    whether there is a last confirmed position."""

    __slots__ = ("flat", "flat_x", "flat_P", "held", "holding")

    def __init__(self):
        self.flat = np.zeros(ekf_step.FUSED_STATE)
        self.flat_x, self.flat_P, self.held = self.flat[0:4], self.flat[4:20], self.flat[20:22]
        self.flat_P[:] = np.eye(4).ravel(order="F")
        self.holding = False

    @property
    def x(self):
        return self.flat_x.reshape(4, 1)

    @x.setter
    def x(self, value):
        self.flat_x[:] = np.ravel(value)

    @property
    def P(self):
        return self.flat_P.reshape(4, 4, order="F")

    @P.setter
    def P(self, value):
        self.flat_P[:] = np.ravel(value, order="F")


class _Call:
    """A casadi Function evaluated on preallocated numpy buffers (casadi's
    FunctionBuffer): its inputs ``args`` and outputs ``res``, flat, column-major;
    ``args`` given are used in place (shared with the caller)."""

    def __init__(self, function, **args):
        self._buffer, self._evaluate = function.buffer()
        names = function.name_in()
        self.args = [args.get(names[i], np.zeros(function.nnz_in(i))) for i in range(function.n_in())]
        self.res = [np.zeros(function.nnz_out(i)) for i in range(function.n_out())]
        for i, a in enumerate(self.args):
            self._buffer.set_arg(i, memoryview(a))
        for i, r in enumerate(self.res):
            self._buffer.set_res(i, memoryview(r))

    def __call__(self):
        self._evaluate()


_MISSED = Update("missed", float("nan"))


class FastTargetEKF(TargetEKF):
    """:class:`TargetEKF` with its predict and update through the generated EKF
    steps (:func:`~interception.estimation.ekf_step.fused_step_function`,
    :func:`~interception.estimation.ekf_step.fused_coast_function`: filterpy's
    algebra, operation for operation) evaluated on preallocated buffers: one
    call of a few microseconds a control step instead of filterpy's hundred or
    more. A predict is held until the filter is next used, so that a predict
    and the update that follows it are one call (predict, gate, clutter test,
    update, the last confirmed position and the track's outputs); what the
    filter decides (gating, clutter test, confirmation, loss, checks) is
    TargetEKF's, and the numbers equal its filterpy path to rounding (the tests
    hold them to 1e-12). ``TargetEKF`` stays the readable reference.
    ``engine``: where the steps are evaluated, casadi's virtual machine
    (``"vm"``) or compiled to C (``"compiled"``, ``"auto"``:
    :func:`~interception.build.compiled`).

    Examples
    --------
    >>> ekf = FastTargetEKF()
    >>> ekf.update([5.0, 0.3]).status
    'initialised'
    >>> ekf.predict(0.5, 0.0, 0.02)
    >>> ekf.update([4.98, 0.301]).status
    'accepted'
    """

    def __init__(self, config=None, engine="vm"):
        self._moments = _Moments()
        self._pending = False  # a predict held for the next call (its command in self._command)
        self._info = None  # the last call's ekf_step.FUSED_INFO, while it describes the state
        super().__init__(config)
        c = self.config
        m = self._moments
        self._command, self._z, self._confirm = np.zeros(3), np.zeros(2), np.zeros(1)
        self._bound = np.array([self._clutter])
        # the noise model's parameters, or (cartesian) R, written per update: a copy, never _R_default
        noise = np.array(c.noise) if c.measurement == "range-bearing" else np.array(self._R_default.ravel(order="F"))
        self._noise = noise
        shared = {"s": m.flat, "command": self._command, "q": np.array([c.q]), "z": self._z,
                  "noise": noise, "R": noise, "gate": np.array([self._gate]), "bound": self._bound,
                  "confirm": self._confirm}

        def call(function):
            return _Call(build.compiled(function, engine), **shared)
        self._fast_coast = call(ekf_step.fused_coast_function(c.process))
        self._fast_step = call(ekf_step.fused_step_function(c.process, c.measurement))
        self._fast_correct = call(ekf_step.fused_step_function(c.process, c.measurement, predict=False))
        self._fast_track = _Call(build.compiled(ekf_step.track_function(), engine), x=m.flat_x, P=m.flat_P,
                                 held=m.held)
        self._cartesian = c.measurement == "cartesian"

    # ------------------------------------------------------------ state
    def _new_filter(self):
        m = self._moments
        self._pending, self._info = False, None
        m.flat_x[:] = 0.0
        m.flat_P[:] = np.eye(4).ravel(order="F")

    @property
    def _kf(self):
        """The moments, with a held predict applied (what TargetEKF's methods read and set)."""
        if self._pending:
            self._settle()
        return self._moments

    def _settle(self):
        """Apply the held predict."""
        f = self._fast_coast
        f()
        self._moments.flat[:] = f.res[0]
        self._info, self._pending = f.res[1], False

    @property
    def confirmed_position(self):
        m = self._kf
        return (float(m.held[0]), float(m.held[1])) if m.holding else None

    @confirmed_position.setter
    def confirmed_position(self, value):
        m = self._kf
        m.holding = value is not None
        if m.holding:
            m.held[:] = value
        self._info = None

    def set_state(self, x, P):
        super().set_state(x, P)
        self._info = None

    def restore(self, snapshot):
        self._pending = False
        super().restore(snapshot)
        self._info = None

    def estimate(self):
        if not self.initialised:
            return None
        vx, vy, x1, x2 = self._kf.flat_x.tolist()
        return (x1, x2, vx, vy)

    def _track_info(self):
        """(bearing, held_bearing, sigma_pos, sigma_r, sigma_c) of the current state: from the
        last call, or computed."""
        if self._pending:
            self._settle()
        info = self._info
        if info is None:
            f = self._fast_track
            f()
            return f.res[0][0], f.res[1][0], f.res[2][0], f.res[3][0], f.res[4][0]
        return info[0], info[1], info[2], info[3], info[4]

    @property
    def bearing(self):
        return float(self._track_info()[0])

    @property
    def confirmed_bearing(self):
        return float(self._track_info()[1]) if self._kf.holding else NO_TRACK

    @property
    def sigma_pos(self):
        return float(self._track_info()[2]) if self.initialised else NO_TRACK

    @property
    def line_of_sight_deviation(self):
        if not self.initialised:
            return NO_TRACK, NO_TRACK
        info = self._track_info()
        return float(info[3]), float(info[4])

    def track(self):
        """:meth:`TargetEKF.track`, the bearings and the deviations from the last call."""
        bearing, held_bearing, sigma, sigma_r, sigma_c = self._track_info()
        has_track = self.has_track
        since = self.since_accepted
        window = self.config.confirm_window
        holding = self._moments.holding
        if (has_track and since <= window) or (self.initialised and not holding):  # reacquire_bearing
            aim = float(bearing)
        else:
            aim = float(held_bearing) if holding else NO_TRACK
        if not self.initialised:
            sigma = sigma_r = sigma_c = NO_TRACK
        confirmed = has_track and self.hits >= self.config.confirm_hits and since <= window
        return {"track_age": float(since) if has_track else NO_TRACK, "track_confirmed": float(confirmed),
                "sigma_pos": float(sigma), "sigma_r": float(sigma_r), "sigma_c": float(sigma_c),
                "reacquire_bearing": aim}

    # ------------------------------------------------------------ filter steps
    def predict(self, v, omega, T):
        """:meth:`TargetEKF.predict`, held until the filter is next used (then one call with the update)."""
        if not (type(v) is float and type(omega) is float and type(T) is float  # else TargetEKF's checks
                and -math.inf < v < math.inf and -math.inf < omega < math.inf and 0.0 < T < math.inf):
            v, omega = check.number("v", v), check.number("omega", omega)
            T = check.positive("T", T)
        if not self.initialised:
            return
        if self._pending:
            self._settle()
        command = self._command
        command[0], command[1], command[2] = v, omega, T
        self._pending = True
        self.since_accepted += T

    def update(self, z, R=None):
        """:meth:`TargetEKF.update`: with a live track, the held predict and the gated
        update in one call (:func:`~interception.estimation.ekf_step.fused_step_function`)."""
        if z is None:
            return _MISSED
        z = self._checked_z(z)
        cartesian = self._cartesian
        if R is not None and not cartesian:
            raise ValueError("R must be None for range-bearing measurements (the noise model gives it)")
        R_given = self._cartesian_R(R) if cartesian else None
        if not self.initialised or self.lost:
            status = "reinitialised" if self.initialised else "initialised"
            if self._pending:
                self._settle()
            self._initialise(z, R_given)
            self._keep_confirmed()
            return Update(status, float("nan"))
        c = self.config
        hits = 1 if self.since_accepted > c.confirm_window else min(self.hits + 1, c.confirm_hits)
        self._confirm[0] = hits >= c.confirm_hits  # the track is confirmed by this update, if it is applied
        self._z[0], self._z[1] = z[0], z[1]
        if cartesian:
            self._noise[:] = R_given.ravel(order="F")
            self._bound[0] = self._clutter_bound(z)
        f = self._fast_step if self._pending else self._fast_correct
        f()
        m = self._moments
        m.flat[:] = f.res[0]
        info = f.res[1]
        self._info, self._pending = info, False
        nis = float(info[_NIS])
        if not info[_ACCEPTED]:
            self.rejections += 1
            return Update("rejected", nis)
        if not info[_DEFINITE]:  # cannot happen with R > 0 (Joseph form); never keep such a P
            raise ValueError("the update would make P indefinite; it was not applied")
        self.hits = hits
        self.since_accepted, self.rejections = 0.0, 0
        if self._confirm[0]:
            m.holding = True
        return Update("accepted", nis)

    def _checked_z(self, z):
        """z as a pair of floats when it plainly is one (two finite numbers, a positive
        depth for range-bearing); anything else goes through TargetEKF's checks."""
        if (type(z) is np.ndarray and z.shape == (2,)) or (type(z) in (list, tuple) and len(z) == 2):
            try:
                z0, z1 = float(z[0]), float(z[1])
            except (TypeError, ValueError):
                return super()._checked_z(z)
            if math.isfinite(z0) and math.isfinite(z1) and (z0 > 0 or self._cartesian):
                return (z0, z1)
        return super()._checked_z(z)
