"""How good is it: the experiments, the sweep, the minimum-time oracle and the comparison of interceptors.

:mod:`~interception.comparison.experiments` measures the paper's Table I, the
recorded pedestrians and the figures; :mod:`~interception.comparison.sweep`
varies parameters over many seeds; ``oracle`` bounds how early any controller
could arrive; and ``compare`` puts the interceptors (``interception.interceptors``)
side by side against it. All run many episodes on the batch engine.
"""

from .compare import mean_ci, wilson
from .oracle import OracleResult

__all__ = ["OracleResult", "mean_ci", "wilson"]
