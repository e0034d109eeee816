"""Prediction-based interception with a specified approach angle.

A unicycle robot drives to where a walking person will be and arrives from a
specified angle (head-on: in front of the person, facing them), then stops at
a safe distance. Every formula is derived in ``derivations/`` (sympy) and
runs here as a generated casadi function.

Main entry points: :func:`control_law` (eq. 14), :class:`InterceptionController`
and :class:`ControllerConfig` for a robot loop, :func:`simulate` for a
closed-loop episode; :class:`TargetEKF` and :class:`FilterConfig`, the
person's filter with its track management, whose :meth:`~interception.estimation.ekf.TargetEKF.track`
the controller takes with the estimate.
"""

from interception.control.controller import Command, ControllerConfig, InterceptionController, control_law
from interception.estimation.ekf import FilterConfig, TargetEKF

__all__ = ["Command", "ControllerConfig", "FilterConfig", "InterceptionController", "TargetEKF", "control_law"]
__version__ = "0.1.0"
