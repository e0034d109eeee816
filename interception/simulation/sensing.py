"""Camera + EKF: the estimate the controller gets in the closed loop.

:class:`CameraEKF` has the interface of the simulator's ``PerfectSensing``:
once per control step it predicts the filter over the step with the command
the robot applied, points the camera at the estimated bearing while the
track is fresh (an accepted detection within ``confirm_window``), at the last
confirmed bearing once it is stale (kept in F_R as the robot moves: the
camera does not chase a coasting prediction), or sweeps it from there while
there is no track, first towards where the person was last seen going;
takes the camera's detections, updates the filter and returns (xi1, xi2,
vtx_R, vty_R); :meth:`CameraEKF.track` then gives the track's state (age,
confirmation, position uncertainty, the deviations of the distance and of the
closing speed along the line of sight, the last confirmed bearing), which the
controller takes with the estimate. The true state it is given is used by
the camera to take its pictures and, separately, to score the estimate (NEES,
RMS errors); the estimate itself sees the truth only through detections.

A detection that arrives late (camera latency) is applied at the step of its
frame and the later steps are predicted again (the filter's state at each of
the last steps is kept for this).
"""

from collections import deque
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from interception import generated as G
from interception import validation as check
from interception.simulation.camera import Camera, CameraConfig, detection_interval, view_limit
from interception.estimation.ekf import STATE, FastTargetEKF, FilterConfig, TargetEKF, matrix
from interception.estimation.imm import MODEL_SETS, SENSING_MODELS, IMMConfig, TrackedIMM


@dataclass(frozen=True)
class EstimationConfig:
    """The camera and the filter. With ``noise_from_camera`` (the default) the
    filter's range-bearing noise model is the camera's (the detector's
    calibrated accuracy), and so are its false-detection density and
    detection probability (the clutter test and the track score's); otherwise
    the filter's own values are used."""

    filter: FilterConfig = field(default_factory=FilterConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    noise_from_camera: bool = True
    #: the person's motion model: "cv" (eq. 7's EKF), "ct" (the turning walker's EKF),
    #: "imm" (both, ``imm.TrackedIMM``) or "imm3" (both and the steady turn); with "ct",
    #: "imm" and "imm3" the track gives the policy the person's turn rate
    model: str = "cv"

    def __post_init__(self):
        check.choice("model", self.model, SENSING_MODELS)

    def filter_config(self):
        """The filter's configuration, with the camera's noise model if so chosen."""
        if not self.noise_from_camera:
            return self.filter
        c = self.camera
        clutter = c.p_outlier / ((c.max_range - c.min_range) * min(c.fov, 2 * np.pi))
        return self.filter.replace(sigma_depth0=c.sigma_depth0, depth_fraction=c.depth_fraction,
                                   sigma_bearing=c.sigma_bearing, clutter_density=clutter,
                                   p_detect=max(1.0 - c.p_miss, 1e-6))

    def replace(self, **changes):
        return replace(self, **changes)

    def as_dict(self):
        return asdict(self)


def _tracker(config, fast=False, engine="vm"):
    """The filter of ``config.model``, with TargetEKF's interface (``fast``: the
    constant-velocity EKF through the generated steps, :class:`~interception.estimation.ekf.FastTargetEKF`,
    evaluated by ``engine``)."""
    if config.model == "cv":
        return FastTargetEKF(config.filter_config(), engine) if fast else TargetEKF(config.filter_config())
    return TrackedIMM(IMMConfig(filter=config.filter_config(), models=MODEL_SETS[config.model]))


class _Step:
    """One control step in the replay buffer."""

    __slots__ = ("t", "command", "T", "prior", "detections")

    def __init__(self, t, command, T, prior):
        self.t, self.command, self.T, self.prior, self.detections = t, command, T, prior, []


class CameraEKF:
    """Camera and EKF in the loop; ``history`` and ``summary()`` score the estimate.

    Examples
    --------
    >>> sensing = CameraEKF(seed=3)
    >>> est = sensing.estimate(0.0, (0.0, 0.0, 0.0), (6.0, 2.0), (0.0, -1.0), (0.0, 0.0), 0.02)
    >>> [round(e, 1) for e in est]  # (xi1, xi2, vtx_R, vty_R); true (6, 2, 0, -1)
    [6.1, 2.0, 0.0, 0.0]
    """

    def __init__(self, config=None, seed=None, fast=False, engine="vm"):
        self.config = config or EstimationConfig()
        self.seed = seed
        #: the filter's steps through the generated functions (:class:`~interception.estimation.ekf.FastTargetEKF`)
        #: instead of filterpy (:class:`~interception.estimation.ekf.TargetEKF`, the reference); the same numbers
        self.fast = bool(fast)
        #: with ``fast``: where its steps are evaluated (:class:`~interception.estimation.ekf.FastTargetEKF`'s ``engine``)
        self.engine = engine
        self.reset(seed)

    def reset(self, seed=None):
        """Start a new episode (the camera's Generator seeded with ``seed``, or the constructor's)."""
        seed = self.seed if seed is None else seed
        self.ekf = _tracker(self.config, self.fast, self.engine)
        self.camera = Camera(self.config.camera, seed)
        self._acquired = False
        self._steps = deque()
        self._rows = {k: [] for k in ("t", "estimate", "variance", "truth", "nees", "tracked", "event",
                                      "track_age", "confirmed", "sigma_pos", "sigma_r", "sigma_c")}
        self._events = []  # (status, nis, outlier) per detection, when first used

    # ------------------------------------------------------------ the loop
    def estimate(self, t, pose, person_position, person_velocity, command, T):
        """The estimate (xi1, xi2, vtx_R, vty_R) at time t; see the module docstring."""
        t = check.number("t", t)
        T = check.positive("T", T)
        pose = tuple(matrix("pose", pose, (3,)))
        person_position = tuple(matrix("person_position", person_position, (2,)))
        person_velocity = tuple(matrix("person_velocity", person_velocity, (2,)))
        v, omega = (float(c) for c in matrix("command", command, (2,)))

        ekf, camera = self.ekf, self.camera
        if self._acquired:
            ekf.predict(v, omega, T)
        self._steps.append(_Step(t, (v, omega), T, ekf.snapshot()))
        horizon = self.config.camera.latency + 2 * T
        while self._steps and self._steps[0].t < t - horizon:
            self._steps.popleft()

        lock_on = not self._acquired
        if lock_on:
            detections = [camera.acquire(t, pose, person_position, person_velocity)]
            self._acquired = True
        else:
            if not ekf.has_track:
                camera.scan(T)
            elif ekf.fresh or ekf.confirmed_position is None:
                camera.point(ekf.bearing, T)
            else:  # stale: hold the last confirmed bearing, do not chase the coasting prediction
                camera.point(ekf.confirmed_bearing, T, follow=False)
            detections = camera.capture(t, pose, person_position, person_velocity)
        event = "none"
        for detection in detections:
            event = self._use(detection)
        if lock_on:  # the detector's lock-on is the person's (never false): it confirms the track
            ekf.confirm()
        self._record(t, pose, person_position, person_velocity, event)
        return ekf.estimate()

    def track(self):
        """The track's state for the controller (:meth:`~interception.estimation.ekf.TargetEKF.track`):
        ``{"track_age", "track_confirmed", "sigma_pos", "sigma_r", "sigma_c", "reacquire_bearing"}``."""
        return self.ekf.track()

    def view_limit(self, omega_max):
        """The bearing up to which a controller turning at ``omega_max`` keeps the
        person in this camera's view (:func:`~interception.simulation.camera.view_limit`), rad."""
        return view_limit(self.config.camera, omega_max)

    def detection_interval(self):
        """The longest the track waits for its next detection with no frame missed
        (:func:`~interception.simulation.camera.detection_interval`), s."""
        return detection_interval(self.config.camera)

    def _use(self, detection):
        """Apply a detection at the step of its frame, replaying later steps."""
        index = next((i for i, s in enumerate(self._steps) if abs(s.t - detection.t) < 1e-9), None)
        if index is None:  # older than the buffer: too late to use
            self._events.append(("late", float("nan"), detection.outlier))
            return "late"
        self._steps[index].detections.append(detection)
        ekf = self.ekf
        if index < len(self._steps) - 1:
            # Late: back to the frame's step, all its detections in order, then forward again.
            ekf.restore(self._steps[index].prior)
            for d in self._steps[index].detections:
                result = self._apply(self._steps[index], d)
            for step in list(self._steps)[index + 1:]:
                ekf.predict(*step.command, step.T)
                step.prior = ekf.snapshot()
                for d in step.detections:
                    self._apply(step, d)
        else:
            result = self._apply(self._steps[index], detection)
        self._events.append((result.status, result.nis, detection.outlier))
        return result.status

    def _apply(self, step, detection):
        c = self.ekf.config
        if c.measurement == "range-bearing":
            return self.ekf.update(detection.z)
        var_d, var_b = G.range_bearing_variance(detection.depth, *c.noise)
        xi1, xi2, p11, p12, p22 = (float(o) for o in G.range_bearing_position(*detection.z, var_d, var_b))
        return self.ekf.update((xi1, xi2), np.array([[p11, p12], [p12, p22]]))

    def _record(self, t, pose, person_position, person_velocity, event):
        xi1, xi2, vtx, vty = (float(o) for o in G.relative_state(*pose, *person_position, *person_velocity))
        truth = np.array([vtx, vty, xi1, xi2])
        x, P = self.ekf.x, self.ekf.P
        error = x - truth
        rows = self._rows
        rows["t"].append(t)
        rows["estimate"].append(x)
        rows["variance"].append(np.diag(P).copy())
        rows["truth"].append(truth)
        rows["nees"].append(float(error @ np.linalg.solve(P, error)))
        rows["tracked"].append(not self.ekf.lost)
        rows["event"].append(event)
        rows["track_age"].append(self.ekf.track_age)
        rows["confirmed"].append(self.ekf.confirmed)
        rows["sigma_pos"].append(self.ekf.sigma_pos)
        sigma_r, sigma_c = self.ekf.line_of_sight_deviation
        rows["sigma_r"].append(sigma_r)
        rows["sigma_c"].append(sigma_c)

    # ------------------------------------------------------------ results
    @property
    def history(self):
        """Per-step arrays: ``t``; ``estimate``, ``variance`` (the diagonal of P)
        and ``truth`` as N x 4 in the state order [vtx_R, vty_R, xi1, xi2];
        ``nees``; ``tracked`` (False while the track is lost); ``event`` (what
        the step's detection did: none, initialised, accepted, rejected, ...);
        ``track_age``, ``confirmed``, ``sigma_pos``, ``sigma_r``, ``sigma_c`` (the controller's track inputs)."""
        out = {k: np.array(v) for k, v in self._rows.items()}
        for k in ("estimate", "variance", "truth"):
            out[k] = out[k].reshape(-1, 4)
        out["state"] = STATE
        return out

    def summary(self):
        """The estimation figures of the episode (JSON-serialisable)."""
        h = self.history
        tracked = h["tracked"]
        error = h["estimate"] - h["truth"]
        statuses = [s for s, _, _ in self._events]
        gated = [(s, nis, outlier) for s, nis, outlier in self._events if s in ("accepted", "rejected")]
        accepted_nis = [nis for s, nis, _ in gated if s == "accepted"]
        gate = self.ekf.config.gate

        def rms(columns):
            e = error[tracked][:, columns]
            return float(np.sqrt(np.mean(np.sum(e ** 2, axis=1)))) if len(e) else float("nan")

        counts = self.camera.counts
        return {
            "sensing": "camera-ekf",
            "process": self.ekf.config.process,
            "measurement": self.ekf.config.measurement,
            "q": self.ekf.config.q,
            "gate": gate,
            "rms_position_error": rms([2, 3]),
            "rms_velocity_error": rms([0, 1]),
            "mean_nees": float(np.mean(h["nees"][tracked])) if tracked.any() else float("nan"),
            "mean_nis": float(np.mean(accepted_nis)) if accepted_nis else float("nan"),
            "nis_outside_gate": (sum(nis > gate for _, nis, _ in gated) / len(gated)) if gated else 0.0,
            "rejected": statuses.count("rejected"),
            "rejected_outliers": sum(s == "rejected" and o for s, _, o in self._events),
            "accepted_outliers": sum(s in ("accepted", "initialised", "reinitialised") and o
                                     for s, _, o in self._events),
            "outliers": counts["outliers"],
            "detections_used": sum(s in ("accepted", "initialised", "reinitialised") for s in statuses),
            "detections_missed": counts["missed"],
            "out_of_view": counts["out_of_view"],
            "frames": counts["frames"],
            "reinitialisations": statuses.count("reinitialised"),
            "late": statuses.count("late"),
            "tracked_fraction": float(np.mean(tracked)) if len(tracked) else 0.0,
            "confirmed_fraction": float(np.mean(h["confirmed"])) if len(tracked) else 0.0,
            "occluded": counts["occluded"],
            "model": self.config.model,
        }
