"""Pure pursuit of the person: the naive baseline.

The robot turns its heading onto the line of sight to where the person is now
(velocity pursuit, the oldest guidance law; Shneydor, *Missile Guidance and
Pursuit*, Horwood 1998, ch. 2), ``omega = k2 * bearing``, and drives at
``v = v_max cos(bearing)`` while the person is ahead (0 behind): generated
``pursuit_law`` (``derivations/baselines.py``). No
prediction and no approach angle: it ends up behind a person who walks away
and beside one who crosses; it is what a robot does that only "goes to the person".
"""

import functools

import casadi as ca

from interception import generated as G
from interception.control import policy as _policy
from .interface import interceptor


@functools.cache
def law():
    x = {n: ca.SX.sym(n) for n in ("xi1", "xi2", "vtx_R", "vty_R", "beta", "k2", "v_max")}
    distance, bearing, theta_e, sigma, _ = G.error_coordinates(x["xi1"], x["xi2"], x["vtx_R"], x["vty_R"], x["beta"])
    v, omega = G.pursuit_law(bearing, x["v_max"], x["k2"])
    return ca.Function("pursuit_law", list(x.values()), [v, omega, _policy.APPROACH, distance, bearing, theta_e, sigma],
                       list(x), ["v", "omega", "mode", "e", "alpha", "theta_e", "sigma"])


@functools.cache
def function():
    return interceptor("pursuit", law())
