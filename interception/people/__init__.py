"""The people the robot intercepts: synthetic walkers and recorded pedestrians.

A walker (:mod:`~interception.people.walkers`) gives the person's position and
velocity at any time: straight, sinusoidal, circular, stop-and-go, U-turn, or a
recorded track through a spline; :mod:`~interception.people.pedestrians` reads
the recordings (ETH/UCY ``obsmat`` files, two shipped in
``interception/data/pedestrians/``) into tracks, their clock and the robot's
start. Nothing here knows the robot: every other family may use it.
"""

from .pedestrians import Clock, Track
from .walkers import CircleWalker, RecordedWalker, SineWalker, StandingPerson, StopAndGoWalker, StraightWalker, UTurnWalker

__all__ = ["CircleWalker", "Clock", "RecordedWalker", "SineWalker", "StandingPerson", "StopAndGoWalker", "StraightWalker",
           "Track", "UTurnWalker"]
