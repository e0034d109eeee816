"""Interception controllers behind one interface, to compare with ours.

Every interceptor is a casadi Function with the policy's named inputs and the
outputs (v, omega, mode, ...), inside the same safety stop, brake and
saturation (:mod:`~interception.interceptors.interface`); the MPC is a solver
in Python behind the same envelope. Use :func:`controller` for a robot loop or
:func:`interception.simulation.simulation.simulate`::

    from interception.simulation import simulation
    from interception.simulation import scenarios
    from interception import interceptors
    s = scenarios.get("straight")
    episode = simulation.simulate(s, controller=interceptors.controller("png", s.controller))

``NAMES``: ours, ours-no-prediction, paper, paper-no-prediction, pursuit, png,
impact-angle, mpc. Each is documented with its source in its module.
"""

from dataclasses import dataclass
from typing import Callable

from . import impact_angle, ours, png, pursuit
from .interface import OUTPUTS, Controller, envelope_function, input_names, interceptor


@dataclass(frozen=True)
class Interceptor:
    """An interceptor: what it is, its Function, and its settings from the scenario's."""

    name: str
    description: str
    function: Callable  #: () -> casadi.Function; None for the MPC
    configure: Callable  #: ControllerConfig -> ControllerConfig
    policy: bool = False  #: the policy itself: the batch engine runs it

    def controller(self, config, **options):
        """A controller object for ``config`` (the scenario's settings);
        ``options`` go to :class:`~interception.interceptors.mpc.MPCController`."""
        config = self.configure(config)
        if self.function is None:
            from . import mpc
            return mpc.MPCController(config, **options)
        return Controller(self.function(), config)


def _same(config):
    return config


INTERCEPTORS = {i.name: i for i in (
    Interceptor("ours", "the default policy: stand-off goal predicted over the time to go",
                lambda: ours.function("ours"), lambda c: ours.configure("ours", c), policy=True),
    Interceptor("ours-no-prediction", "the default policy aimed at the stand-off point now",
                lambda: ours.function("ours"), lambda c: ours.configure("ours", c, predict=False), policy=True),
    Interceptor("paper", "the paper's design: goal at the person predicted n T ahead, n = 50",
                lambda: ours.function("paper"), lambda c: ours.configure("paper", c), policy=True),
    Interceptor("paper-no-prediction", "the paper's design aimed at the person now",
                lambda: ours.function("paper"), lambda c: ours.configure("paper", c, predict=False), policy=True),
    Interceptor("pursuit", "pure pursuit of the person (velocity pursuit)", pursuit.function, _same),
    Interceptor("png", f"proportional navigation, N = {png.NAVIGATION_CONSTANT:g}", png.function, _same),
    Interceptor("impact-angle", "impact-angle-constrained optimal guidance (Ryoo, Cho, Tahk 2005) "
                "on the predicted stand-off point", impact_angle.function, _same),
    Interceptor("mpc", "model predictive interceptor (casadi + ipopt, receding horizon)", None, _same),
)}
NAMES = tuple(INTERCEPTORS)


def get(name):
    """The interceptor called ``name``, or a ValueError listing them."""
    try:
        return INTERCEPTORS[name]
    except KeyError:
        raise ValueError(f"interceptor must be one of {', '.join(NAMES)}, got {name!r}") from None


def controller(name, config, **options):
    """A controller object of interceptor ``name`` with the settings ``config``
    (``options``: the MPC's, e.g. ``every``, ``realtime``)."""
    return get(name).controller(config, **options)


__all__ = ["INTERCEPTORS", "NAMES", "OUTPUTS", "Controller", "Interceptor", "controller", "envelope_function",
           "get", "input_names", "interceptor"]
