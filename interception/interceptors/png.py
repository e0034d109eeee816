"""Proportional navigation (PNG): turn at N times the rate of the line of sight.

``omega = N * lambda_dot`` at constant speed ``v = v_max``, with the
line-of-sight rate in the world frame from the relative estimate,
``lambda_dot = (xi1 vty_R - xi2 (vtx_R - v)) / |xi|^2`` (v the robot's speed,
the previous command; generated ``png_law``, ``derivations/baselines.py``), and the navigation constant ``N = 3``
(``NAVIGATION_CONSTANT``), the usual choice (Zarchan, *Tactical and Strategic
Missile Guidance*, 6th ed., AIAA 2012, ch. 2: N = 3 to 5; N = 3 minimises the
integral of the squared command for a constant-velocity target). PNG
drives the line-of-sight rate to zero, i.e. onto a collision course with the
person: it meets a walker on a straight line in about the shortest time a
constant-speed vehicle can, but from whatever side the geometry gives, so
its approach-angle error is whatever the start makes it, and it needs to start
roughly pointed at the person.
"""

import functools

import casadi as ca

from interception import generated as G
from interception.control import policy as _policy
from .interface import interceptor

#: N of ``omega = N lambda_dot``.
NAVIGATION_CONSTANT = 3.0


@functools.cache
def law(N=NAVIGATION_CONSTANT):
    x = {n: ca.SX.sym(n) for n in ("xi1", "xi2", "vtx_R", "vty_R", "v_prev", "beta", "v_max")}
    xi1, xi2, vtx, vty = x["xi1"], x["xi2"], x["vtx_R"], x["vty_R"]
    distance, bearing, theta_e, sigma, _ = G.error_coordinates(xi1, xi2, vtx, vty, x["beta"])
    omega, _ = G.png_law(xi1, xi2, vtx, vty, x["v_prev"], N)
    return ca.Function("png_law", list(x.values()),
                       [x["v_max"], omega, _policy.APPROACH, distance, bearing, theta_e, sigma],
                       list(x), ["v", "omega", "mode", "e", "alpha", "theta_e", "sigma"])


@functools.cache
def function(N=NAVIGATION_CONSTANT):
    return interceptor("png", law(N))
