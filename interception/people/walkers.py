"""How the person moves: paths in the world frame F_W.

A walker answers ``state(t) -> (position, velocity)``, both 2-vectors in F_W
(m, m/s), and ``states(t) -> (positions, velocities)`` for a whole time grid
(arrays of shape (N, 2)), for engines that evaluate episodes in one go. The
velocity is the exact time derivative of the position (tests check it by
integration). The target model of eq. (1) is a constant world velocity;
walkers that weave, turn, stop or reverse test the controller beyond it.

These paths are the simulated world, not part of the controller's model: they
are written here, independently of derivations/, on purpose.

Speeds: people walk at about 1.0-1.4 m/s (preferred walking speed of adults
about 1.3 m/s; the recorded data sets here have medians of 1.25 and 1.39 m/s).
``speed`` is each walker's speed along its mean direction; for the sine
walkers the speed along the path rises to sqrt(speed^2 + (2 pi f A)^2) at the
zero crossings (``peak_speed``).
"""

from dataclasses import dataclass, replace

import numpy as np

from interception import validation as check

#: The range of walking speeds the named scenarios use, m/s.
WALKING_SPEEDS = (1.0, 1.4)


def _unit(heading):
    return np.array([np.cos(heading), np.sin(heading)])


def _grid(t):
    """``t`` as a 1-D float array (a scalar becomes one element)."""
    return np.atleast_1d(np.asarray(t, dtype=float))


class _Walker:
    """``state`` from ``states``: one time is a grid of one."""

    def state(self, t):
        positions, velocities = self.states(t)
        return positions[0], velocities[0]

    def with_speed(self, speed):
        """The same path walked at ``speed`` m/s."""
        return replace(self, speed=speed)


@dataclass(frozen=True)
class StraightWalker(_Walker):
    """Walks from ``start`` along ``heading`` (rad, in F_W) at ``speed`` (m/s)."""

    start: tuple = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 1.2

    def __post_init__(self):
        check.finite_array("start", self.start)
        check.number("heading", self.heading)
        check.number("speed", self.speed, low=0.0, high=3.0)

    def state(self, t):
        velocity = self.speed * np.array([np.cos(self.heading), np.sin(self.heading)])
        return np.asarray(self.start, float) + velocity * t, velocity

    def states(self, t):
        t = _grid(t)
        velocity = self.speed * _unit(self.heading)
        return np.asarray(self.start, float) + np.outer(t, velocity), np.tile(velocity, (t.size, 1))


@dataclass(frozen=True)
class StandingPerson(_Walker):
    """Stands still at ``position``; has no walking direction."""

    position: tuple = (0.0, 0.0)

    def __post_init__(self):
        check.finite_array("position", self.position)

    def state(self, t):
        return np.asarray(self.position, float), np.zeros(2)

    def states(self, t):
        n = _grid(t).size
        return np.tile(np.asarray(self.position, float), (n, 1)), np.zeros((n, 2))

    def with_speed(self, speed):
        return self


@dataclass(frozen=True)
class SineWalker(_Walker):
    """Weaves about a straight line: from ``start`` along ``heading`` at
    ``speed`` (m/s), displaced sideways by ``amplitude`` sin(2 pi f t) (m, to
    the left of the walking direction), ``frequency`` f in Hz."""

    start: tuple = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 1.1
    amplitude: float = 0.5
    frequency: float = 0.1

    def __post_init__(self):
        check.finite_array("start", self.start)
        check.number("heading", self.heading)
        check.number("speed", self.speed, low=0.0, high=3.0)
        check.number("amplitude", self.amplitude, low=0.0, high=5.0)
        check.number("frequency", self.frequency, low=0.0, high=2.0)

    @property
    def peak_speed(self):
        """The largest speed along the path, at the zero crossings, m/s."""
        return float(np.hypot(self.speed, 2 * np.pi * self.frequency * self.amplitude))

    def states(self, t):
        t = _grid(t)
        u, n = _unit(self.heading), _unit(self.heading + np.pi / 2)
        w = 2 * np.pi * self.frequency
        along, side = self.speed * t, self.amplitude * np.sin(w * t)
        positions = np.asarray(self.start, float) + np.outer(along, u) + np.outer(side, n)
        velocities = np.outer(np.full_like(t, self.speed), u) + np.outer(self.amplitude * w * np.cos(w * t), n)
        return positions, velocities


@dataclass(frozen=True)
class CircleWalker(_Walker):
    """Walks a circle of ``radius`` (m) at ``speed`` (m/s), starting at ``start``
    along ``heading``; ``turn`` +1 turns left (counter-clockwise), -1 right."""

    start: tuple = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 1.2
    radius: float = 5.0
    turn: int = 1

    def __post_init__(self):
        check.finite_array("start", self.start)
        check.number("heading", self.heading)
        check.number("speed", self.speed, low=0.0, high=3.0)
        check.number("radius", self.radius, low=0.0, low_open=True)
        check.choice("turn", self.turn, (1, -1))

    @property
    def center(self):
        return np.asarray(self.start, float) + self.turn * self.radius * _unit(self.heading + np.pi / 2)

    def states(self, t):
        t = _grid(t)
        phi = self.heading - self.turn * np.pi / 2 + self.turn * self.speed / self.radius * t
        radial = np.column_stack([np.cos(phi), np.sin(phi)])
        tangent = np.column_stack([-np.sin(phi), np.cos(phi)])
        return self.center + self.radius * radial, self.turn * self.speed * tangent


@dataclass(frozen=True)
class StopAndGoWalker(_Walker):
    """Walks straight from ``start`` along ``heading``, stopping now and then:
    ``walk`` s at ``speed``, slowing down over ``ramp`` s, standing ``pause`` s,
    speeding up over ``ramp`` s, and again. The speed ramps are half cosines,
    so the speed is continuous (a person does not stop dead)."""

    start: tuple = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 1.2
    walk: float = 3.0
    pause: float = 2.0
    ramp: float = 0.6

    def __post_init__(self):
        check.finite_array("start", self.start)
        check.number("heading", self.heading)
        check.number("speed", self.speed, low=0.0, high=3.0)
        check.number("walk", self.walk, low=0.0)
        check.number("pause", self.pause, low=0.0)
        check.positive("ramp", self.ramp)

    @property
    def period(self):
        return self.walk + 2 * self.ramp + self.pause

    def _travel(self, tau):
        """Speed and distance walked at time ``tau`` into a cycle."""
        S, W, R, P = self.speed, self.walk, self.ramp, self.pause
        speed, distance = np.empty_like(tau), np.empty_like(tau)
        phases = (
            (tau < W, lambda x: S + 0 * x, lambda x: S * x),
            ((tau >= W) & (tau < W + R),
             lambda x: S / 2 * (1 + np.cos(np.pi * (x - W) / R)),
             lambda x: S * W + S / 2 * ((x - W) + R / np.pi * np.sin(np.pi * (x - W) / R))),
            ((tau >= W + R) & (tau < W + R + P), lambda x: 0 * x, lambda x: S * W + S * R / 2 + 0 * x),
            (tau >= W + R + P,
             lambda x: S / 2 * (1 - np.cos(np.pi * (x - W - R - P) / R)),
             lambda x: S * W + S * R / 2 + S / 2 * ((x - W - R - P) - R / np.pi * np.sin(np.pi * (x - W - R - P) / R))),
        )
        for mask, v, d in phases:
            speed[mask], distance[mask] = v(tau[mask]), d(tau[mask])
        return speed, distance

    def states(self, t):
        t = _grid(t)
        cycles, tau = np.divmod(t, self.period)
        speed, distance = self._travel(tau)
        distance = distance + cycles * self.speed * (self.walk + self.ramp)
        u = _unit(self.heading)
        return np.asarray(self.start, float) + np.outer(distance, u), np.outer(speed, u)


@dataclass(frozen=True)
class UTurnWalker(_Walker):
    """Walks straight from ``start`` along ``heading`` at ``speed`` for
    ``turn_after`` s, turns back on a half circle of ``radius`` (m; ``turn``
    +1 to the left, -1 to the right) and walks back the other way."""

    start: tuple = (0.0, 0.0)
    heading: float = 0.0
    speed: float = 1.2
    turn_after: float = 3.0
    radius: float = 0.75
    turn: int = 1

    def __post_init__(self):
        check.finite_array("start", self.start)
        check.number("heading", self.heading)
        check.number("speed", self.speed, low=0.0, low_open=True, high=3.0)
        check.number("turn_after", self.turn_after, low=0.0)
        check.positive("radius", self.radius)
        check.choice("turn", self.turn, (1, -1))

    def states(self, t):
        t = _grid(t)
        S, r, s = self.speed, self.radius, self.turn
        u, n = _unit(self.heading), _unit(self.heading + np.pi / 2)
        t1 = self.turn_after
        t2 = t1 + np.pi * r / S
        turn_start = np.asarray(self.start, float) + S * t1 * u
        positions, velocities = np.empty((t.size, 2)), np.empty((t.size, 2))
        before, during, after = t < t1, (t >= t1) & (t < t2), t >= t2
        positions[before] = np.asarray(self.start, float) + np.outer(S * t[before], u)
        velocities[before] = S * u
        phi = self.heading - s * np.pi / 2 + s * S / r * (t[during] - t1)
        positions[during] = turn_start + s * r * n + r * np.column_stack([np.cos(phi), np.sin(phi)])
        velocities[during] = s * S * np.column_stack([-np.sin(phi), np.cos(phi)])
        positions[after] = turn_start + 2 * s * r * n - np.outer(S * (t[after] - t2), u)
        velocities[after] = -S * u
        return positions, velocities


class RecordedWalker(_Walker):
    """A recorded person: positions ``xy`` (N, 2) at times ``t`` (N,), s from
    the start of the track, interpolated by a cubic spline through the
    samples (scipy ``make_interp_spline``, not-a-knot ends); the velocity is
    the spline's derivative. Before the first and after the last sample the
    person goes on at the end velocity (the track covers the episode; the
    extension only keeps a time grid that overshoots by a sample finite).

    ``label`` names the track in messages (file and person id).
    """

    def __init__(self, t, xy, label="recorded"):
        from scipy.interpolate import make_interp_spline

        t = check.finite_array("t", t)
        xy = check.finite_array("xy", xy)
        if t.ndim != 1 or xy.shape != (t.size, 2):
            raise ValueError(f"{label}: t must have shape (N,) and xy (N, 2), got {t.shape} and {xy.shape}")
        if t.size < 4:
            raise ValueError(f"{label}: a track needs at least 4 samples for a cubic spline, got {t.size}")
        if np.any(np.diff(t) <= 0):
            raise ValueError(f"{label}: sample times must increase strictly")
        self.t, self.xy, self.label = t - t[0], xy, label
        self._spline = make_interp_spline(self.t, xy, k=3)
        self._velocity = self._spline.derivative()

    def __repr__(self):
        return f"RecordedWalker({self.label!r}, {self.t.size} samples, {self.duration:.1f} s)"

    def __reduce__(self):  # pickle the samples, not the splines
        return (RecordedWalker, (self.t, self.xy, self.label))

    @property
    def duration(self):
        """Length of the track, s."""
        return float(self.t[-1])

    @property
    def speed(self):
        """Mean speed along the track (path length over duration), m/s."""
        return float(np.sum(np.hypot(*np.diff(self.xy, axis=0).T)) / self.duration)

    def states(self, t):
        t = _grid(t)
        inside = np.clip(t, 0.0, self.duration)
        positions, velocities = self._spline(inside), self._velocity(inside)
        return positions + velocities * (t - inside)[:, None], velocities

    def with_speed(self, speed):
        """The same path walked faster or slower: time scaled by mean speed / ``speed``."""
        speed = check.positive("speed", speed)
        return RecordedWalker(self.t * self.speed / speed, self.xy, self.label)
