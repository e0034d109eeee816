"""An episode of the simulation with what the robot's sensors gave its loop.

:func:`record` runs :func:`~interception.simulation.simulate` with the
scenario's :class:`~interception.sensing.CameraEKF` and keeps, per control
step, the detections the filter was given: with the poses and commands of the
episode, everything a robot would have logged (a detector's output and the
odometry), which the C library's example and the ROS 2 bags replay.
"""

from ..sensing import CameraEKF
from ..simulation import simulate


class RecordingCameraEKF(CameraEKF):
    """:class:`~interception.sensing.CameraEKF` that keeps the detections it uses, per step."""

    def reset(self, seed=None):
        super().reset(seed)
        self.detections = []  #: per control step, the detections used (in order)

    def estimate(self, t, pose, person_position, person_velocity, command, T):
        self.detections.append([])
        return super().estimate(t, pose, person_position, person_velocity, command, T)

    def _use(self, detection):
        self.detections[-1].append(detection)
        return super()._use(detection)


def record(scenario, config=None, duration=None):
    """(episode, detections): ``simulate`` with the camera + EKF, and per step the
    list of :class:`~interception.camera.Detection` the filter was given."""
    sensing = RecordingCameraEKF(scenario.estimation, seed=scenario.seed)
    episode = simulate(scenario, config, sensing=sensing, duration=duration)
    return episode, sensing.detections
