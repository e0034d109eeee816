"""Recorded people as interception targets: the ETH/UCY ``obsmat`` format.

An ``obsmat`` file has one row of eight whitespace-separated numbers per
(frame, person): ``frame person_id pos_x pos_z pos_y vel_x vel_z vel_y``, in
metres and m/s on the ground plane (``pos_z`` and ``vel_z`` are the vertical
axis, always 0, and are ignored). A person's rows need not be contiguous:
they are grouped by id and sorted by frame. Each track becomes a
:class:`~interception.people.walkers.RecordedWalker`: a cubic spline through the
samples, its velocity the spline's derivative, at any simulation rate.

The clock (:func:`clock`). The files are annotated every
``ANNOTATION_INTERVAL`` = 0.4 s, but the frame counter does not advance by the
same amount in every file (by 10 per annotation in ETH "Hotel" and UCY
"Zara01", by 6 in ETH "Univ"). Each file's seconds per frame are inferred
from its own data, twice: from the frame spacing (0.4 s over the most common
advance of the counter between a person's consecutive rows), and from the
velocity columns (the median over a file's steps of displacement over
velocity times frame advance, for steps of at least ``CLOCK_MIN_SPEED``).
The two must agree within ``CLOCK_TOLERANCE`` (10 %), or the file is refused
with both figures; the period used is the frame spacing's, exact when the
check passes. A file whose velocity columns are all zero is timed by its
frame spacing alone. ``frame_period`` (``--frame-period S``) sets the period
and skips the inference.

The recordings (:data:`RECORDINGS`, see ``data/pedestrians/README.md``),
shipped with the package and named by :func:`recording`: ETH "Hotel"
(``eth_hotel``, Pellegrini et al., ICCV 2009) and UCY "Zara01"
(``ucy_zara01``, Lerner et al., Computer Graphics Forum 2007). Every function
here takes such a name or the path of an obsmat file of one's own. The
``recorded`` scenario is person ``RECORDED_PERSON`` of Zara01.

Where the robot starts (:func:`robot_start`): ``AHEAD`` m ahead of the
person's first position along their initial walking direction and ``SIDE`` m
to their left, facing across their path (towards it). It must turn by about
90 degrees and get onto the path in front of them, like the ``straight``
scenario. The initial walking direction is that of the displacement over the
first ``LOOK`` s (of the whole track, for a person who barely moves then).
"""

import functools
import pathlib
from dataclasses import asdict, dataclass

import numpy as np

from interception import validation as check
from interception.people.walkers import RecordedWalker

#: Time between two annotations of a person in the ETH/UCY recordings, s (2.5 Hz).
ANNOTATION_INTERVAL = 0.4
#: Largest relative difference between the clock of the velocity columns and that of the frame spacing.
CLOCK_TOLERANCE = 0.1
#: Steps with a recorded speed below this (m/s) do not enter the velocity clock: there the ratio is noise.
CLOCK_MIN_SPEED = 0.3
#: Fewest such steps for a velocity clock; with fewer, the frame spacing alone times the file.
CLOCK_MIN_STEPS = 5
#: Shortest track a robot can be expected to intercept from :func:`robot_start`, s:
#: a person at 1.3 m/s passes the robot's start, AHEAD m ahead, after about 7 s.
MIN_TRACK_DURATION = 8.0
#: The robot start rule: m ahead of the person, m to their left, s of walking that set "ahead".
AHEAD, SIDE, LOOK = 9.0, 3.0, 2.0
#: The folder of the shipped recordings.
DATA = pathlib.Path(__file__).parent.parent / "data" / "pedestrians"
#: The shipped recordings by name.
RECORDINGS = {"eth_hotel": DATA / "eth_hotel.obsmat.txt", "ucy_zara01": DATA / "ucy_zara01.obsmat.txt"}
#: The ``recorded`` scenario's person: 14.4 s of UCY Zara01 on a path that bends by about 40 deg.
RECORDED_TRACK = RECORDINGS["ucy_zara01"]
RECORDED_PERSON = 143


def recording(name):
    """The path of the shipped recording ``name`` (a key of :data:`RECORDINGS`).

    Examples
    --------
    >>> recording("eth_hotel").name
    'eth_hotel.obsmat.txt'
    """
    try:
        return RECORDINGS[name]
    except (KeyError, TypeError):
        raise ValueError(f"recording must be one of {', '.join(RECORDINGS)}, got {name!r}") from None


def resolve(source):
    """The file of ``source``: a shipped recording's name, or a path."""
    return RECORDINGS[source] if isinstance(source, str) and source in RECORDINGS else pathlib.Path(source)


@dataclass(frozen=True)
class Clock:
    """How a file's frame counter maps to time, and the figures it was inferred from."""

    frame_period_s: float  #: seconds per unit of the frame counter
    source: str  #: "frame spacing, checked by the velocity columns", "frame spacing" or "given"
    frame_step: float | None  #: most common advance of the counter between a person's rows
    velocity_period_s: float | None  #: seconds per frame implied by the velocity columns
    steps: int  #: steps of at least CLOCK_MIN_SPEED behind velocity_period_s

    def as_dict(self):
        return asdict(self)


@dataclass(frozen=True)
class Track:
    """One person's samples: times (s, from their first frame) and positions (m)."""

    file: str
    person: int
    t: np.ndarray
    xy: np.ndarray
    frame_period_s: float  #: the clock the times were computed with, s per frame

    @property
    def duration(self):
        return float(self.t[-1] - self.t[0])

    @property
    def label(self):
        return f"{self.file} person {self.person}"

    def walker(self):
        return RecordedWalker(self.t, self.xy, label=self.label)


def load(path, frame_period=None):
    """All tracks of an ``obsmat`` file, ``{person_id: Track}``, ids ascending.

    Parameters
    ----------
    path : str
        A shipped recording's name (:data:`RECORDINGS`) or the path of an obsmat file (also a ``pathlib.Path``).
    frame_period : float, optional
        Seconds per frame; inferred from the file (:func:`clock`) if not given.

    Raises
    ------
    ValueError
        The file is missing or unreadable, a row does not have eight finite
        numbers, a person appears twice in one frame, there are no rows, or
        the clock of the velocity columns and that of the frame spacing disagree.
    """
    return dict(_load(str(resolve(path)), _period(frame_period))[1])


def clock(path, frame_period=None):
    """The file's :class:`Clock`: inferred (module docstring), or ``frame_period`` s per frame if given.

    Raises
    ------
    ValueError
        As :func:`load`; for an inconsistent file the message names both clocks.
    """
    return _load(str(resolve(path)), _period(frame_period))[0]


def _period(frame_period):
    return None if frame_period is None else check.positive("frame_period", frame_period)


def _rows(path):
    name = pathlib.Path(path).name
    try:
        text = pathlib.Path(path).read_text()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"track file {path} cannot be read: {getattr(exc, 'strerror', None) or exc}") from None
    try:  # the fast path for a well-formed file; the loop below finds the line that is not
        data = np.loadtxt(text.splitlines(), ndmin=2) if text.strip() else np.empty((0, 0))
        if data.shape[1:] == (8,) and data.shape[0] > 0 and np.all(np.isfinite(data)):
            return data
    except ValueError:
        pass
    rows = []
    for number, line in enumerate(text.splitlines(), 1):
        fields = line.split()
        if not fields:
            continue
        try:
            values = [float(f) for f in fields]
        except ValueError:
            values = None
        if values is None or len(values) != 8 or not np.all(np.isfinite(values)):
            raise ValueError(f"{name}: line {number} must have 8 finite numbers "
                             f"(frame person_id pos_x pos_z pos_y vel_x vel_z vel_y), got {line.strip()[:80]!r}")
        rows.append(values)
    if not rows:
        raise ValueError(f"{name}: no rows; expected the obsmat format "
                         f"(frame person_id pos_x pos_z pos_y vel_x vel_z vel_y)")
    return np.array(rows)


def _people(name, data):
    """Each person's rows, sorted by frame: ``[(id, rows)]``."""
    out = []
    data = data[np.lexsort((data[:, 0], data[:, 1]))]  # by person, then by frame
    starts = np.flatnonzero(np.diff(data[:, 1])) + 1
    for r in np.split(data, starts):
        person = r[0, 1]
        if np.any(np.diff(r[:, 0]) == 0):
            raise ValueError(f"{name}: person {int(person)} appears twice in frame "
                             f"{int(r[np.argmax(np.diff(r[:, 0]) == 0), 0])}")
        out.append((int(person), r))
    return out


def infer_clock(name, people):
    """The :class:`Clock` of a file from its people's rows (module docstring)."""
    steps = [np.diff(r[:, 0]) for _, r in people if len(r) > 1]
    if not steps:  # nobody seen twice: no time passes in any track
        return Clock(ANNOTATION_INTERVAL / 10, "frame spacing (no person seen twice; assumed)", None, None, 0)
    advance = np.concatenate(steps)
    values, counts = np.unique(advance, return_counts=True)
    step = float(values[np.argmax(counts)])
    spacing = ANNOTATION_INTERVAL / step
    ratios = []
    for _, r in people:
        frames, displacement = np.diff(r[:, 0]), np.diff(r[:, [2, 4]], axis=0)
        velocity = 0.5 * (r[1:, [5, 7]] + r[:-1, [5, 7]])  # either end's convention, to first order
        speed2 = np.sum(velocity ** 2, axis=1)
        moving = speed2 >= CLOCK_MIN_SPEED ** 2
        ratios.append(np.sum(displacement * velocity, axis=1)[moving] / (speed2[moving] * frames[moving]))
    ratios = np.concatenate(ratios)
    if ratios.size < CLOCK_MIN_STEPS:
        return Clock(spacing, "frame spacing", step, None, int(ratios.size))
    measured = float(np.median(ratios))
    if not abs(measured / spacing - 1.0) <= CLOCK_TOLERANCE:
        raise ValueError(
            f"{name}: inconsistent clock: the velocity columns give {measured:.4g} s per frame "
            f"(median over {ratios.size} steps), the frame spacing {spacing:.4g} s "
            f"({step:g} frames per {ANNOTATION_INTERVAL:g} s annotation): "
            f"{100 * abs(measured / spacing - 1):.0f} % apart, more than {100 * CLOCK_TOLERANCE:.0f} %; "
            f"give the frame period (--frame-period S)")
    return Clock(spacing, "frame spacing, checked by the velocity columns", step, measured, int(ratios.size))


@functools.lru_cache(maxsize=8)
def _load(path, frame_period):
    name = pathlib.Path(path).name
    people = _people(name, _rows(path))
    if frame_period is None:
        timing = infer_clock(name, people)
    else:
        timing = Clock(frame_period, "given", None, None, 0)
    tracks = tuple((p, Track(name, p, (r[:, 0] - r[0, 0]) * timing.frame_period_s, r[:, [2, 4]].copy(),
                             timing.frame_period_s)) for p, r in people)
    return timing, tracks


def track(path, person, min_duration=MIN_TRACK_DURATION, frame_period=None):
    """The track of ``person`` in the file, at least ``min_duration`` s long.

    Raises
    ------
    ValueError
        As :func:`load`; an unknown id (naming the range of ids in the file),
        or a track too short to intercept (naming its duration and the minimum).
    """
    tracks = load(path, frame_period)
    try:
        tr = tracks[int(person)]
    except (KeyError, ValueError, TypeError):
        ids = sorted(tracks)
        raise ValueError(f"{resolve(path).name}: no person {person!r}; its {len(ids)} ids run from "
                         f"{ids[0]} to {ids[-1]}") from None
    if tr.duration < min_duration or tr.t.size < 4:
        raise ValueError(f"{tr.label}: the track lasts {tr.duration:.1f} s ({tr.t.size} samples); "
                         f"interception needs at least {min_duration:g} s and 4 samples")
    return tr


def people(path, min_duration=MIN_TRACK_DURATION, frame_period=None):
    """The ids of the people of the file whose tracks last at least ``min_duration`` s."""
    return [p for p, tr in load(path, frame_period).items() if tr.duration >= min_duration and tr.t.size >= 4]


def walking_direction(walker):
    """The person's initial walking direction, rad: that of their displacement
    over the first ``LOOK`` s, or over the whole track if that is under 0.5 m
    (0 for a person who never moves 0.5 m)."""
    p0 = walker.state(0.0)[0]
    for horizon in (min(LOOK, walker.duration), walker.duration):
        d = walker.state(horizon)[0] - p0
        if np.hypot(*d) >= 0.5:
            return float(np.arctan2(d[1], d[0]))
    return 0.0


def robot_start(walker, ahead=AHEAD, side=SIDE):
    """The robot's start pose (x, y, theta) for a recorded person (module docstring)."""
    heading = walking_direction(walker)
    u = np.array([np.cos(heading), np.sin(heading)])
    n = np.array([-u[1], u[0]])
    xy = walker.state(0.0)[0] + ahead * u + side * n
    return (float(xy[0]), float(xy[1]), float(np.arctan2(-n[1], -n[0])))
