"""Ours and the paper's design, as interceptors: :func:`interception.control.policy.policy` wrapped.

* ``ours``: the default policy (aimed at the stand-off point d_stop in front
  of the person, predicted over the time to go);
* ``paper``: the paper's design (He, Fang, Zhang), aimed at the predicted
  person with the fixed horizon n T, n = 50 (1 s at 50 Hz; the paper does not
  give its n), as :data:`interception.comparison.experiments.DESIGNS` defines it.

Without prediction (``predict=False``) both aim at where the person is now.
"""

import functools

from interception.control import policy as _policy
from .interface import interceptor


@functools.cache
def function(design="ours"):
    """The interceptor Function of ``design`` ("ours" or "paper")."""
    if design == "ours":
        return interceptor("ours", _policy.policy(), enveloped=True)
    if design == "paper":
        return interceptor("paper", _policy.policy(goal="person", horizon="fixed"), enveloped=True)
    raise ValueError(f"design must be 'ours' or 'paper', got {design!r}")


def configure(design, config, predict=True):
    """The controller settings of ``design`` from the scenario's."""
    if design == "paper":
        config = config.replace(goal="person", horizon_mode="fixed", horizon=50)
    return config.replace(predict=predict)
