"""Named scenarios: where the robot starts, how the person walks, the
controller settings and the camera, fully specified.

The default, ``straight``, is not a trivial one: the person walks diagonally
across the robot's view from its left front, on a line that passes 2.8 m from
the robot, so the robot has to turn by about 55 degrees and get across onto
the person's path, in front of them, facing them.

The walkers of the paper's Table I (``straight``, ``sine-low``, ``sine-high``,
``circle``) share that geometry, as the paper's did ("initial pose of the
mobile robot, the desired interception angle, and the distance between the
robot and the pedestrian, are all set the same"): the person starts 9 m ahead
and 8 m to the left (12 m away, within the camera's 15 m), heading -125 deg
on average; the robot starts at the origin facing +x; beta = 0 (head-on).

Common settings (the :class:`~interception.ControllerConfig` and
:class:`~interception.simulation.sensing.EstimationConfig` defaults, stated in every
scenario): the robot is an indoor service base of the
Pioneer / TurtleBot class, v_max = 1.0 m/s (a brisk walk; faster is unsafe
among people) and omega_max = 1.5 rad/s; control at 50 Hz (T = 0.02 s);
gains k1 = 1.5 /s, k2 = 6 /s; the time-to-go horizon (at most 10 s) aimed at
the stand-off point d_stop = 1 m in front of the person; a pan-tilt camera at
15 Hz with a 60 deg field of view, 15 m range, 5 cm + 3 % depth noise, 0.01 rad
bearing noise, 5 % misses and 2 % false detections, and the EKF with the
derived process model. People walk at 1.0-1.4 m/s (``walkers.WALKING_SPEEDS``);
a person faster than the robot can be intercepted head-on only by getting
in front of them in time.

Motion limits of the robot class (``ROBOT_LIMITS``; off in the scenarios, see
:class:`~interception.ControllerConfig`): a TurtleBot 2 (Kobuki) base's
velocity smoother defaults, 1.0 m/s^2 linear (its hardware allows 2.0) and
2.0 rad/s^2 angular acceleration (``turtlebot_bringup``,
``param/defaults/smoother.yaml``: ``accel_lim_v: 1.0``, ``accel_lim_w: 2.0``).
Pass them with ``scenario.controller.replace(**ROBOT_LIMITS)`` or
``interception simulate --a-max 1 --alpha-max 2``.
"""

from dataclasses import dataclass, field, replace

import numpy as np

from interception.control.controller import ControllerConfig
from interception.simulation.sensing import EstimationConfig
from interception.people.walkers import (CircleWalker, RecordedWalker, SineWalker, StandingPerson, StopAndGoWalker, StraightWalker,
                      UTurnWalker)


@dataclass(frozen=True)
class Scenario:
    """A closed-loop episode, fully specified."""

    name: str
    description: str
    robot_start: tuple  #: (x, y, theta) in F_W, m and rad
    walker: object  #: a walker: state(t) -> (position, velocity) in F_W
    controller: ControllerConfig = field(default_factory=ControllerConfig)
    duration: float = 40.0  #: give up after this long, s
    seed: int = 0
    estimation: EstimationConfig = field(default_factory=EstimationConfig)  #: camera and filter

    def replace(self, **changes):
        return replace(self, **changes)

    def sensing(self, perfect=False):
        """The scenario's camera + EKF (seeded with ``seed`` at each episode's
        reset), or the true state with ``perfect``."""
        from interception.simulation.sensing import CameraEKF
        from interception.simulation.simulation import PerfectSensing

        return PerfectSensing() if perfect else CameraEKF(self.estimation, seed=self.seed)

    def with_speed(self, speed):
        """The same scenario with the person walking at ``speed`` m/s (a recorded
        person's episode, which lasts as long as their track, stretched with it)."""
        walker = self.walker.with_speed(speed)
        duration = self.duration
        if isinstance(self.walker, RecordedWalker) and duration == self.walker.duration:
            duration = walker.duration
        return replace(self, walker=walker, duration=duration)


#: The acceleration limits of the robot class (a TurtleBot 2 base's velocity smoother defaults):
#: linear a_max, m/s^2, and angular alpha_max, rad/s^2.
ROBOT_LIMITS = {"a_max": 1.0, "alpha_max": 2.0}

#: The mean heading of the Table I walkers, rad (that of ``straight``).
_TABLE_HEADING = np.deg2rad(-125.0)

SCENARIOS = {
    s.name: s
    for s in (
        Scenario(
            "straight",
            "A person walks at 1.2 m/s from 9 m ahead and 8 m to the left of the robot, heading -125 deg, "
            "on a line that passes 2.8 m from the robot. The robot starts at the origin facing +x and must "
            "stand in the person's path, facing them (beta = 0): a final heading of 55 deg.",
            robot_start=(0.0, 0.0, 0.0),
            walker=StraightWalker(start=(9.0, 8.0), heading=np.deg2rad(-125.0), speed=1.2),
        ),
        Scenario(
            "stationary",
            "A person stands 6 m ahead and 4 m to the left. With no walking direction the robot "
            "approaches along the line of sight and stops at the stand-off distance, facing them.",
            robot_start=(0.0, 0.0, 0.0),
            walker=StandingPerson(position=(6.0, 4.0)),
        ),
        Scenario(
            "sine-low",
            "Table I, low-frequency sine: the straight walker's start and mean heading, weaving 0.6 m to "
            "either side with a 10 s period (11 m wavelength) at 1.1 m/s along the line; the walking "
            "direction swings by +-19 deg, the speed along the path is 1.10-1.16 m/s.",
            robot_start=(0.0, 0.0, 0.0),
            walker=SineWalker(start=(9.0, 8.0), heading=_TABLE_HEADING, speed=1.1, amplitude=0.6, frequency=0.1),
            seed=2,
        ),
        Scenario(
            "sine-high",
            "Table I, high-frequency sine: the straight walker's start and mean heading, weaving 0.2 m to "
            "either side with a 2.5 s period (2.75 m wavelength) at 1.1 m/s along the line; the walking "
            "direction swings by +-25 deg, the speed along the path is 1.10-1.21 m/s.",
            robot_start=(0.0, 0.0, 0.0),
            walker=SineWalker(start=(9.0, 8.0), heading=_TABLE_HEADING, speed=1.1, amplitude=0.2, frequency=0.4),
            seed=3,
        ),
        Scenario(
            "circle",
            "Table I, circle: from the straight walker's start and heading, the person walks a circle of "
            "10 m radius at 1.2 m/s, turning right (towards the robot's side of the path): the walking "
            "direction turns by 6.9 deg/s, so a constant-velocity prediction is always off.",
            robot_start=(0.0, 0.0, 0.0),
            walker=CircleWalker(start=(9.0, 8.0), heading=_TABLE_HEADING, speed=1.2, radius=10.0, turn=-1),
            seed=4,
        ),
        Scenario(
            "stop-and-go",
            "The straight walker's path at 1.2 m/s, but the person stops now and then: 3 s walking, "
            "0.6 s slowing down, 2 s standing, 0.6 s speeding up, and again. While they stand the "
            "robot approaches them along the line of sight; the prediction overshoots as they slow down.",
            robot_start=(0.0, 0.0, 0.0),
            walker=StopAndGoWalker(start=(9.0, 8.0), heading=_TABLE_HEADING, speed=1.2, walk=3.0, pause=2.0,
                                   ramp=0.6),
            seed=5,
        ),
        Scenario(
            "u-turn",
            "A person 8.8 m away walks away from the robot (heading 55 deg, at 1.2 m/s) for 2.5 s, turns "
            "back to the right on a half circle of 0.75 m radius and walks back towards it on a line that "
            "passes 2.7 m from the robot. The prediction first leads the robot away, then has to reverse.",
            robot_start=(0.0, 0.0, 0.0),
            walker=UTurnWalker(start=(6.0, 6.5), heading=np.deg2rad(55.0), speed=1.2, turn_after=2.5,
                               radius=0.75, turn=-1),
            seed=6,
        ),
    )
}
DEFAULT = "straight"
#: The walkers of the paper's Table I, in its order.
TABLE_I = ("straight", "sine-low", "sine-high", "circle")


def recorded(path, person, robot_start=None, seed=0, min_duration=None, frame_period=None):
    """A recorded person of an ETH/UCY ``obsmat`` file (or of a shipped
    recording, by name: ``"eth_hotel"``, ``"ucy_zara01"``) as a scenario.

    The person walks their track (see :mod:`interception.people.pedestrians`), timed
    by the file's clock (:func:`~interception.people.pedestrians.clock`, or
    ``frame_period`` s per frame if given); the episode lasts as long as the
    track (then they have left the scene). The robot starts at
    ``robot_start`` (x, y, theta), or by the documented rule
    :func:`~interception.people.pedestrians.robot_start` (ahead of the person and to
    their left, facing across their path). Controller and camera: the common settings.

    Raises
    ------
    ValueError
        Invalid file (or an inconsistent clock), unknown person, a track too
        short to intercept, or a robot start that is not three finite numbers.
    """
    from interception.people import pedestrians
    from interception import validation as check

    tr = pedestrians.track(path, person, pedestrians.MIN_TRACK_DURATION if min_duration is None else min_duration,
                           frame_period)
    walker = tr.walker()
    if robot_start is None:
        start = pedestrians.robot_start(walker)
    else:
        start = tuple(float(x) for x in check.finite_array("robot_start", robot_start))
        if len(start) != 3:
            raise ValueError(f"robot_start must be three numbers x, y, theta (m, m, rad), got {robot_start!r}")
    return Scenario(
        f"{tr.file}#{tr.person}",
        f"Recorded person {tr.person} of {tr.file}: {tr.duration:.1f} s (frame period {tr.frame_period_s:.4g} s), "
        f"mean speed {walker.speed:.2f} m/s; "
        f"robot start ({start[0]:.2f}, {start[1]:.2f}, {np.rad2deg(start[2]):.0f} deg).",
        robot_start=start, walker=walker, duration=tr.duration, seed=seed,
    )


def _shipped_recorded():
    from interception.people import pedestrians

    s = recorded(pedestrians.RECORDED_TRACK, pedestrians.RECORDED_PERSON, seed=7)
    return s.replace(
        name="recorded",
        description="A real pedestrian: person 143 of the UCY Zara01 recording (shipped with the package; "
                    "frame period 0.04 s), 14.4 s at 1.06 m/s on a path that bends by about 40 deg, interpolated by "
                    "a cubic spline. "
                    "The robot starts by the recorded-person rule: 9 m ahead of the person and 3 m to their "
                    "left, facing across their path. The episode ends with the track.",
    )


SCENARIOS["recorded"] = _shipped_recorded()


def get(name):
    """The scenario called ``name``, or a ValueError listing the known ones."""
    try:
        return SCENARIOS[name]
    except KeyError:
        raise ValueError(f"target must be one of {', '.join(SCENARIOS)}, got {name!r}") from None
