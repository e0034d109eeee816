"""The control law: from the person's estimate to the robot's command (v, omega).

:mod:`~interception.control.policy` is the policy as casadi expressions: the
predicted goal (eq. 8), the control law (eqs. 10-14), the switch law, the
saturation and the safety stop; ``controller`` runs it step by step for a
robot loop (:class:`~interception.InterceptionController`, with
:func:`~interception.control_law`, eq. 14, for single calls). It imports the
estimation's prediction of a turning person, never the simulator.
"""

from .controller import Command, ControllerConfig, InterceptionController, control_law

__all__ = ["Command", "ControllerConfig", "InterceptionController", "control_law"]
