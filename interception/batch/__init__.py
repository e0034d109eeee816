"""The closed loop as casadi Functions: many episodes at once, and python-control systems.

:mod:`~interception.batch.episode_step` composes one step of the simulator's
loop (camera, filter, policy, robot) from the generated functions;
:mod:`~interception.batch.batch` rolls it out over time and maps it over
episodes (compiled to C when a compiler is present), equal to
:func:`interception.simulation.simulation.simulate` to 1e-9; and
:mod:`~interception.batch.systems` offers the same parts as python-control
systems. The comparisons, the sweep and the C export run on it.
"""

from .batch import Task
from .episode_step import Layout

__all__ = ["Layout", "Task"]
