"""The robot's panning camera and person detector, simulated (pan only: no tilt is modelled).

Frames are taken at ``rate`` (15 Hz by default, slower than the 50 Hz control
loop). In each frame the detector reports the person's depth and bearing in
the robot frame F_R, with noise: the depth from the person's apparent height,
whose error grows with range (sigma_d^2 = sigma_d0^2 + (c_d d)^2, c_d = 3 %
by default), and the bearing from the image position (0.01 rad). The person
is seen only within the image's field of view around the pan angle, and
between ``min_range`` and ``max_range``; a visible person is missed with
probability ``p_miss``; with probability ``p_outlier`` the detector reports
something else instead (a uniformly random depth and image position); each
detection reaches the filter ``latency`` seconds after its frame, except the
lock-on detection (:meth:`Camera.acquire`), which is used at once. In the
``occlusions`` windows the camera sees nothing at all (the frames are taken
and their random numbers drawn, so the rest of the run is the same).

Pointing (:meth:`Camera.point`): the pan turns towards the bearing at
``pan_rate``, within +- ``pan_limit``. A bearing beyond the limits (behind a
camera of less than 360 deg) is held at the limit on the side the pan is
already on while the image, which covers ``fov / 2`` beyond it, still
contains the person: a person crossing +-180 deg behind the robot does not
send the pan the long way round through 0. Otherwise the pan turns to the
limit nearer to the bearing. Scanning (:meth:`Camera.scan`) starts from where the pan
is, in the direction in which the person was last seen moving relative to the pan
(updated only while the pan follows a fresh track). Which bearing the pan is
given is the sensing's choice (:class:`~interception.simulation.sensing.CameraEKF`): a
fresh track's estimate, else the last confirmed bearing, never a coasting
prediction. :func:`view_limit` is the bearing up to which a controller keeps
the person in view.

The true depth and bearing come from the generated eq. (3) (``relative_state``)
and measurement model (``measure_range_bearing``), the noise from the
generated ``range_bearing_variance``. Every random draw comes from one seeded
numpy Generator, a fixed number per frame: the same seed gives the same run.
"""

from collections import deque
from dataclasses import asdict, dataclass, replace

import numpy as np

from interception.simulation import draws as _draws
from interception import generated as G
from interception import validation as check

#: Random numbers drawn per frame: miss, outlier, depth noise, bearing noise, clutter depth, clutter bearing.
DRAWS_PER_FRAME = 6


def lock_on_draws(rng):
    """The draws of the lock-on (:meth:`Camera.acquire`): DRAWS_PER_FRAME standard
    normals, of which the 3rd and 4th are the depth and bearing noise (as in a frame)."""
    return rng.standard_normal(DRAWS_PER_FRAME)


def frame_draws(rng, out=None):
    """The draws of one frame, in the order taken: u_miss, u_outlier (uniform),
    n_depth, n_bearing (standard normal), u_depth, u_bearing (uniform, for a false
    detection). All six are drawn whatever the frame turns out to be, so that the
    stream does not depend on what the camera sees. ``out``: a contiguous array of
    DRAWS_PER_FRAME to fill (returned)."""
    out = np.empty(DRAWS_PER_FRAME) if out is None else out
    rng.random(out=out[0:2])
    rng.standard_normal(out=out[2:4])
    rng.random(out=out[4:6])
    return out


def episode_draws(seed, frames, native=True):
    """Every draw of an episode, drawn up front: the same numbers, in the same
    order, as a ``Camera(seed=seed)`` that locks on and then takes ``frames`` frames.
    With ``native`` (and a C compiler), numpy's generator functions are called in
    C, one call for the episode (:mod:`~interception.simulation.draws`), on the
    Generator of the seed made in C too for a whole number seed >= 0: the same numbers.

    Returns an array (frames + 1, DRAWS_PER_FRAME): row 0 the lock-on's, row j the
    j-th frame's (columns as in :func:`frame_draws`).
    """
    frames = int(frames)
    out = np.empty((frames + 1, DRAWS_PER_FRAME))
    if native and _draws.seeded_draws(seed, frames, out):  # the Generator too made in C, from the seed
        return out
    rng = np.random.default_rng(seed)
    if native and _draws.episode_draws(rng, frames, out):  # the same calls in C: one call for the episode
        return out
    out[0] = lock_on_draws(rng)
    # The same calls as frame_draws, frame after frame, except that a frame's last two
    # uniforms and the next frame's first two, adjacent in the row-major array, are
    # drawn by one call (numpy draws doubles one after the other): a third fewer calls.
    flat = out.reshape(-1)
    if frames:
        rng.random(out=flat[DRAWS_PER_FRAME:DRAWS_PER_FRAME + 2])
    for j in range(1, frames + 1):
        b = DRAWS_PER_FRAME * j
        rng.standard_normal(out=flat[b + 2:b + 4])
        rng.random(out=flat[b + 4:b + 8] if j < frames else flat[b + 4:b + 6])
    return out


def occlusion_windows(windows):
    """``windows`` as a tuple of (t0, t1) float pairs with 0 <= t0 < t1, or a ValueError."""
    out = []
    try:
        pairs = [tuple(w) for w in windows]
    except TypeError:
        raise ValueError(f"occlusions must be a list of (t0, t1) pairs, got {windows!r}") from None
    for w in pairs:
        if len(w) != 2:
            raise ValueError(f"occlusions must be (t0, t1) pairs with 0 <= t0 < t1 (s), got {w!r}")
        t0 = check.number("occlusion start t0", w[0], low=0.0)
        t1 = check.number("occlusion end t1", w[1], low=t0, low_open=True)
        out.append((t0, t1))
    return tuple(out)


@dataclass(frozen=True)
class CameraConfig:
    """Parameters of :class:`Camera`, checked on construction."""

    rate: float = 15.0  #: frames per second, Hz
    fov: float = np.deg2rad(60.0)  #: horizontal field of view of the image, rad
    pan_limit: float = np.deg2rad(170.0)  #: the pan angle stays within +- this, rad (0: fixed camera)
    pan_rate: float = np.deg2rad(180.0)  #: fastest pan, rad/s
    min_range: float = 0.5  #: nearer than this the person does not fit the image, m
    max_range: float = 15.0  #: the detector finds people up to this far (about 45 px tall in a 480 px image), m
    sigma_depth0: float = 0.05  #: depth noise floor, m
    depth_fraction: float = 0.03  #: depth noise per metre of range
    sigma_bearing: float = 0.01  #: bearing noise, rad
    p_miss: float = 0.05  #: probability of missing a visible person in a frame
    p_outlier: float = 0.02  #: probability that a frame reports a false detection
    latency: float = 0.0  #: delay from frame to filter, s
    #: windows (t0, t1), s, in which the camera sees nothing (t0 <= t < t1)
    occlusions: tuple = ()

    def __post_init__(self):
        for name in ("rate", "fov", "pan_rate", "min_range", "sigma_bearing"):
            check.positive(name, getattr(self, name))
        check.number("fov", self.fov, high=2 * np.pi)
        check.number("pan_limit", self.pan_limit, low=0.0, high=np.pi)
        check.number("max_range", self.max_range, low=self.min_range, low_open=True)
        check.number("sigma_depth0", self.sigma_depth0, low=0.0)
        check.number("depth_fraction", self.depth_fraction, low=0.0)
        for name in ("p_miss", "p_outlier"):
            check.number(name, getattr(self, name), low=0.0, high=1.0)
        check.number("latency", self.latency, low=0.0)
        object.__setattr__(self, "occlusions", occlusion_windows(self.occlusions))

    def occluded(self, t):
        """Whether the camera sees nothing at time t."""
        return any(a <= t < b for a, b in self.occlusions)

    @property
    def noise(self):
        """(sigma_d0, c_d, sigma_b), as the filter's range-bearing noise model takes them."""
        return (self.sigma_depth0, self.depth_fraction, self.sigma_bearing)

    def replace(self, **changes):
        return replace(self, **changes)

    def as_dict(self):
        return asdict(self)


@dataclass(frozen=True)
class Detection:
    """One detection, as the detector reports it."""

    t: float  #: time of the frame, s
    depth: float  #: m
    bearing: float  #: in F_R, rad
    outlier: bool  #: simulation truth: not the person (for evaluation only)

    @property
    def z(self):
        return (self.depth, self.bearing)


def pan_target(bearing, pan, pan_limit, fov):
    """Where the pan turns for a person at ``bearing``: the bearing (wrapped), or,
    beyond +-pan_limit, the limit on the side of the current pan while the person
    is in its image (across +-180 deg), else the limit nearer to the bearing."""
    b = float(G.wrap_angle(bearing))
    if abs(b) <= pan_limit:
        return b
    side = pan_limit if pan >= 0 else -pan_limit
    if abs(float(G.wrap_angle(b - side))) <= fov / 2:
        return side
    return pan_limit if b > 0 else -pan_limit


def detection_interval(config):
    """The longest a track waits for its next detection when no frame is missed, s:
    one frame period and the latency after which that frame's detection reaches the
    filter. A controller using this camera takes it as ``unseen_after``: a track no
    older than this is on time."""
    return float(1.0 / config.rate + config.latency)


def view_limit(config, omega_max):
    """The largest bearing (rad, in F_R) at which a controller turning at up to
    ``omega_max`` keeps the person in the camera's next frame: the pan limit plus
    half the field of view, less the turn of one frame period at omega_max; pi
    for a camera that sees all round."""
    return float(min(np.pi, config.pan_limit + config.fov / 2 - omega_max / config.rate))


def fitted_controller(config, camera):
    """The controller configuration ``config`` narrowed to what the camera ``camera``
    (a :class:`CameraConfig`) allows, as the closed loop runs it: ``view_limit`` to
    :func:`view_limit` (the controller keeps the person in view) and ``unseen_after``
    to :func:`detection_interval` (a track older than that counts as late)."""
    return config.replace(view_limit=min(config.view_limit, view_limit(camera, config.omega_max)),
                          unseen_after=min(config.unseen_after, detection_interval(camera)))


def scan_direction(bearing, pan, previous):
    """The side (+1 or -1) of the person relative to the pan, or ``previous`` when straight ahead."""
    side = float(np.sign(float(G.wrap_angle(bearing - pan))))
    return side if side != 0 else previous


class Camera:
    """The simulated camera: frames, field of view, noise, misses, outliers, latency.

    Examples
    --------
    >>> cam = Camera(seed=1)
    >>> d = cam.acquire(0.0, (0.0, 0.0, 0.0), (4.0, 3.0), (0.0, -1.0))
    >>> round(d.depth, 1), round(d.bearing, 2)  # true: 5 m at 0.64 rad
    (5.1, 0.63)
    """

    def __init__(self, config=None, seed=None):
        self.config = config or CameraConfig()
        self.reset(seed)

    def reset(self, seed=None):
        """Start again: pan 0, no frames, the Generator seeded with ``seed``."""
        self.rng = np.random.default_rng(seed)
        self.pan = 0.0
        self._scan_direction = 1.0
        self._next_frame = None
        self._queue = deque()
        self.counts = {"frames": 0, "visible": 0, "missed": 0, "out_of_view": 0, "outliers": 0, "detections": 0,
                       "occluded": 0}

    # ------------------------------------------------------------ pointing
    def point(self, bearing, T, follow=True):
        """Turn the pan towards ``bearing`` (F_R, rad) for T seconds at most pan_rate;
        a bearing beyond the pan limits holds the pan at the limit on its own side.
        With ``follow`` (the bearing of a fresh track) it remembers the side the
        person moves to, for the next :meth:`scan`; without (a held bearing, such
        as the last confirmed one) that side is kept."""
        c = self.config
        if follow:
            self._scan_direction = scan_direction(bearing, self.pan, self._scan_direction)
        target = pan_target(bearing, self.pan, c.pan_limit, c.fov)
        step = c.pan_rate * T
        self.pan += float(np.clip(target - self.pan, -step, step))

    def scan(self, T):
        """Sweep the pan between its limits (looking for a lost person), first
        towards where the person was last seen going."""
        c = self.config
        if c.pan_limit == 0:
            return
        self.pan += self._scan_direction * c.pan_rate * T
        if abs(self.pan) >= c.pan_limit:
            self.pan = float(np.clip(self.pan, -c.pan_limit, c.pan_limit))
            self._scan_direction = -np.sign(self.pan)

    # ------------------------------------------------------------ sensing
    def truth(self, pose, person_position, person_velocity):
        """The person's true (depth, bearing) in F_R, by the generated eqs. (3) and (10)-(11)."""
        xi1, xi2, vtx, vty = G.relative_state(*pose, *person_position, *person_velocity)
        return tuple(float(o) for o in G.measure_range_bearing(vtx, vty, xi1, xi2))

    def visible(self, depth, bearing):
        c = self.config
        return c.min_range <= depth <= c.max_range and abs(float(G.wrap_angle(bearing - self.pan))) <= c.fov / 2

    def acquire(self, t, pose, person_position, person_velocity):
        """The first detection, when the detector locks on: the pan is turned to
        the person and the detection is neither missed nor false (its noise is real).
        The person must be within the camera's range."""
        depth, bearing = self.truth(pose, person_position, person_velocity)
        c = self.config
        if not c.min_range <= depth <= c.max_range:
            raise ValueError(f"person_position must be within {c.min_range:g} to {c.max_range:g} m of the "
                             f"robot for the camera to acquire the person, got {depth:.3g} m")
        self.pan = float(np.clip(bearing, -c.pan_limit, c.pan_limit))
        if not self.visible(depth, bearing):
            raise ValueError(f"person_position must be within the camera's pan range +- "
                             f"{np.rad2deg(c.pan_limit + c.fov / 2):.0f} deg, got bearing "
                             f"{np.rad2deg(bearing):.0f} deg")
        u = lock_on_draws(self.rng)
        self._next_frame = t + 1.0 / c.rate
        self.counts["frames"] += 1
        self.counts["visible"] += 1
        self.counts["detections"] += 1
        return self._noisy(t, depth, bearing, u[2], u[3])

    def capture(self, t, pose, person_position, person_velocity):
        """Take a frame if one is due at time t; return the detections that reach
        the filter at t (a list: empty, or one; more only with a varying latency)."""
        c = self.config
        if self._next_frame is None:
            self._next_frame = t
        if t >= self._next_frame - 1e-9:
            self._next_frame += 1.0 / c.rate
            detection = self._frame(t, pose, person_position, person_velocity)
            if detection is not None:
                self._queue.append(detection)
        out = []
        while self._queue and self._queue[0].t + c.latency <= t + 1e-9:
            out.append(self._queue.popleft())
        return out

    def _frame(self, t, pose, person_position, person_velocity):
        c = self.config
        u_miss, u_outlier, n_depth, n_bearing, u_depth, u_bearing = frame_draws(self.rng)
        self.counts["frames"] += 1
        if c.occluded(t):
            self.counts["occluded"] += 1
            return None
        if u_outlier < c.p_outlier:
            self.counts["outliers"] += 1
            depth = c.min_range + u_depth * (c.max_range - c.min_range)
            bearing = float(G.wrap_angle(self.pan + (u_bearing - 0.5) * c.fov))
            return Detection(t, depth, bearing, True)
        depth, bearing = self.truth(pose, person_position, person_velocity)
        if not self.visible(depth, bearing):
            self.counts["out_of_view"] += 1
            return None
        self.counts["visible"] += 1
        if u_miss < c.p_miss:
            self.counts["missed"] += 1
            return None
        self.counts["detections"] += 1
        return self._noisy(t, depth, bearing, n_depth, n_bearing)

    def _noisy(self, t, depth, bearing, n_depth, n_bearing):
        var_d, var_b = (float(o) for o in G.range_bearing_variance(depth, *self.config.noise))
        measured = max(depth + np.sqrt(var_d) * n_depth, 1e-3)
        return Detection(t, float(measured), float(G.wrap_angle(bearing + np.sqrt(var_b) * n_bearing)), False)
