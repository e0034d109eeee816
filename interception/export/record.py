"""An episode of the simulation with what the robot's sensors gave its loop.

:func:`record` runs :func:`~interception.simulation.simulation.simulate` with the
scenario's :class:`~interception.simulation.sensing.CameraEKF` and keeps, per control
step, the detections the filter was given: with the poses and commands of the
episode, everything a robot would have logged (a detector's output and the
odometry), which the C library's example and the ROS 2 bags replay.
"""

from typing import NamedTuple

from interception.simulation.sensing import CameraEKF
from interception.simulation.simulation import simulate


class RecordingCameraEKF(CameraEKF):
    """:class:`~interception.simulation.sensing.CameraEKF` that keeps the detections it uses, per step."""

    def reset(self, seed=None):
        super().reset(seed)
        self.detections = []  #: per control step, the detections used (in order)
        self.covariances = []  #: per control step, the filter's P after the step (state order of ekf.STATE)

    def estimate(self, t, pose, person_position, person_velocity, command, T):
        self.detections.append([])
        estimate = super().estimate(t, pose, person_position, person_velocity, command, T)
        self.covariances.append(self.ekf.P)
        return estimate

    def _use(self, detection):
        self.detections[-1].append(detection)
        return super()._use(detection)


class Recording(NamedTuple):
    episode: object  #: the :class:`~interception.simulation.simulation.Episode`
    detections: list  #: per control step, the :class:`~interception.simulation.camera.Detection` the filter was given
    covariances: list  #: per control step, the filter's 4 x 4 covariance after the step


def record(scenario, config=None, duration=None):
    """``simulate`` with the scenario's camera + EKF, and what its filter was given."""
    sensing = RecordingCameraEKF(scenario.estimation, seed=scenario.seed)
    episode = simulate(scenario, config, sensing=sensing, duration=duration)
    return Recording(episode, sensing.detections, sensing.covariances)
