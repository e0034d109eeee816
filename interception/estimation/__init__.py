"""The person's estimate: the filters that track them from the camera's detections.

The constant-velocity EKF of eq. (7) with its track management
(:mod:`~interception.estimation.ekf`, its steps as casadi Functions in
:mod:`~interception.estimation.ekf_step`), the turning walker's filter pieces
(``turning``) and the interacting-multiple-model filter that mixes the two
(``imm``), with their checks: NEES/NIS consistency (``consistency``) and
prediction accuracy on recorded people (``prediction_accuracy``). It imports
the generated functions, the input checks and :mod:`interception.people` only.
"""

from .ekf import FastTargetEKF, FilterConfig, TargetEKF, TrackMemory, Update
from .ekf_step import NumpyFunction
from .imm import IMMConfig, TrackedIMM, TurningIMM

__all__ = ["FastTargetEKF", "FilterConfig", "IMMConfig", "NumpyFunction", "TargetEKF", "TrackMemory", "TrackedIMM",
           "TurningIMM", "Update"]
