"""The closed loop in Python, readably: camera, sensing, robot, person, and what counts as an interception.

The camera (:mod:`~interception.simulation.camera`, its random numbers drawn in
C by :mod:`~interception.simulation.draws`) and the filter in the loop
(:mod:`~interception.simulation.sensing`) feed the controller;
:func:`~interception.simulation.simulation.simulate` runs one episode;
:mod:`~interception.simulation.scenarios` names the episodes (Table I's walkers
and recorded people); :mod:`~interception.simulation.metrics` says whether and
how an episode intercepted. This is the reference that the batch engine
(:mod:`interception.batch`) equals to 1e-9.
"""

from .camera import Camera, CameraConfig, Detection
from .scenarios import SCENARIOS, Scenario
from .sensing import CameraEKF, EstimationConfig
from .simulation import Episode, PerfectSensing, simulate

__all__ = ["SCENARIOS", "Camera", "CameraConfig", "CameraEKF", "Detection", "Episode", "EstimationConfig",
           "PerfectSensing", "Scenario", "simulate"]
