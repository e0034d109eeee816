"""The one interface of every interceptor, and the envelope they all share.

An interceptor is a casadi Function with the named inputs of
:func:`interception.control.policy.policy` (the relative estimate xi1, xi2, vtx_R,
vty_R in F_R, the previous command v_prev, omega_prev, the latched ``stopped``,
then ``policy.PARAMETERS``, and whatever the policy gains later: inputs are
matched by name) and the outputs ``OUTPUTS``: at least (v, omega, mode).

A *law* is the part that differs: a casadi Function whose inputs are any of
those names and whose outputs are the raw command (v, omega) and the mode
(``policy.APPROACH`` or ``policy.SETTLE``; optionally ``policy.STOP`` with
its own facing turn), with the error coordinates of the point it aims at
(e, alpha, theta_e, sigma) for the record. :func:`interceptor` wraps a law in
:func:`envelope`, so that every interceptor has the same

* safety stop: v = 0 and turn to face the person (generated ``switch_law``)
  once the person is within the stop band, latched;
* brake: |v| <= brake (distance - d_stop) near the person;
* saturation: (v, omega) scaled by one common factor (generated ``saturate``)
  to |v| <= v_max, |omega| <= omega_max;
* track gate: no motion on a stale, unconfirmed or uncertain track.

It is :func:`interception.control.policy.envelope`, the policy's own: the policy is
wrapped as it is, and on a fresh track the envelope applied once more changes
nothing (the tests check it). Interceptors that are not closed-form (the MPC) compute the
raw command in Python and pass it through the same envelope
(:func:`envelope_function`).
"""

import functools

import casadi as ca
import numpy as np

from interception import generated as G
from interception.control import policy as _policy
from interception.control.controller import FRESH_TRACK, Command, InterceptionController

#: What every interceptor returns.
OUTPUTS = ("v", "omega", "mode", "e", "alpha", "theta_e", "sigma", "lambda")
#: The law's raw outputs the envelope reads.
LAW_OUTPUTS = ("v", "omega", "mode")


def input_names():
    """The interceptors' inputs: those of the policy, in its order."""
    return tuple(_policy.policy().name_in())


def _symbols():
    return {n: ca.SX.sym(n) for n in input_names()}


def _envelope(x, v, omega, mode):
    """The policy's envelope (:func:`interception.control.policy.envelope`) on symbols ``x``,
    for a law whose command is ``v, omega`` in ``mode``: a law that stops
    (``policy.STOP``) stands with its own turn; otherwise the robot faces the
    person by the generated switch law when it halts."""
    distance, bearing, _, sigma_now, vt_now = G.error_coordinates(x["xi1"], x["xi2"], x["vtx_R"], x["vty_R"],
                                                                  x["beta"])
    sigma_now = ca.if_else(vt_now < x["v_walk_min"], bearing, sigma_now)
    own = mode == _policy.STOP
    omega_face = ca.if_else(own, omega, G.switch_law(bearing, sigma_now, vt_now, x["k1"]))
    mode = ca.if_else(own, _policy.SETTLE, mode)
    return _policy.envelope(x, v, omega, mode, omega_face)


@functools.cache
def envelope_function():
    """The envelope as a casadi Function: the interceptor inputs and the raw
    ``v_raw, omega_raw, mode_raw`` in; ``v, omega, mode, lambda`` out."""
    x = _symbols()
    raw = [ca.SX.sym(n) for n in ("v_raw", "omega_raw", "mode_raw")]
    v, omega, mode, lam = _envelope(x, *raw)
    return ca.Function("envelope", [*x.values(), *raw], [v, omega, mode, lam],
                       [*x, "v_raw", "omega_raw", "mode_raw"], ["v", "omega", "mode", "lambda"])


def interceptor(name, law, enveloped=False):
    """The casadi Function of an interceptor: ``law`` (a casadi Function with
    named inputs among :func:`input_names` and outputs including
    ``LAW_OUTPUTS``) inside the envelope; ``enveloped``: the law has it already
    (the policy), and is only given the interface's outputs."""
    x = _symbols()
    unknown = set(law.name_in()) - set(x)
    if unknown:
        raise ValueError(f"law {law.name()}: unknown inputs {sorted(unknown)}; known: {', '.join(x)}")
    out = law.call({n: x[n] for n in law.name_in()})
    if enveloped:
        v, omega, mode, lam = out["v"], out["omega"], out["mode"], out["lambda"]
    else:
        v, omega, mode, lam = _envelope(x, out["v"], out["omega"], out["mode"])
    extra = [out.get(n, ca.SX(np.nan)) for n in ("e", "alpha", "theta_e", "sigma")]
    return ca.Function(name.replace("-", "_"), list(x.values()), [v, omega, mode, *extra, lam],
                       list(x), list(OUTPUTS))


class Controller:
    """An interceptor in a robot's control loop, with the interface of
    :class:`~interception.InterceptionController`: call it with the relative
    estimate each sample; it returns a :class:`~interception.Command`.

    Parameters
    ----------
    function : casadi.Function
        The interceptor (:func:`interceptor`).
    config : ControllerConfig
        The numeric parameters (the policy's, by name).
    """

    def __init__(self, function, config):
        self.function = function
        self.config = config
        self._parameters = dict(zip(_policy.PARAMETERS, InterceptionController(config).parameters))
        self.reset()

    def reset(self):
        """Release the latched stop and forget the previous command."""
        self._last = (0.0, 0.0)
        self._stopped = False

    def inputs(self, xi1, xi2, vtx_R, vty_R, **extra):
        """The Function's named inputs for an estimate (``extra``: inputs the policy gained)."""
        # without the track's state, a fresh confirmed track (as InterceptionController takes it)
        x = {"xi1": xi1, "xi2": xi2, "vtx_R": vtx_R, "vty_R": vty_R, "v_prev": self._last[0],
             "omega_prev": self._last[1], "stopped": float(self._stopped), **FRESH_TRACK, **self._parameters,
             **{n: float(value) for n, value in extra.items()}}
        return {n: x[n] for n in self.function.name_in() if n in x}

    def _command(self, out, x):
        distance, bearing, _, _, vt = (float(o) for o in G.error_coordinates(x["xi1"], x["xi2"], x["vtx_R"],
                                                                             x["vty_R"], x["beta"]))
        cmd = Command(float(out["v"]), float(out["omega"]), _policy.MODES[int(out["mode"])],
                      *(float(out[n]) for n in ("e", "alpha", "theta_e", "sigma")), vt, distance, bearing,
                      float(out["lambda"]), 0.0)
        self._last = (cmd.v, cmd.omega)
        self._stopped = cmd.mode == "stop"
        return cmd

    def __call__(self, xi1, xi2, vtx_R, vty_R, **extra):
        x = self.inputs(float(xi1), float(xi2), float(vtx_R), float(vty_R), **extra)
        out = self.function.call(x)
        return self._command(out, {**self._parameters, **x})
