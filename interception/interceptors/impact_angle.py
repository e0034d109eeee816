"""An impact-angle-constrained guidance law, adapted to the unicycle and the stand-off.

The energy-optimal law with a terminal heading constraint of Ryoo, Cho and
Tahk ("Optimal guidance laws with terminal impact angle constraint", *J.
Guidance, Control, and Dynamics* 28(4), 2005, 724-732; the linear solution
of Kim and Grider, 1973): for a vehicle at speed V with heading gamma, the
line of sight lambda to a stationary target and the desired final heading
gamma_f, the lateral acceleration ``a = V / t_go (6 lambda - 4 gamma - 2 gamma_f)``
brings it to the target with heading gamma_f and the least integral of a^2
(linearised about the final line of sight). As a turn rate (omega = a / V)
in the robot frame, with alpha = lambda - gamma the bearing of the target and
sigma = gamma_f - gamma the desired heading relative to the current one:

    omega = (6 alpha - 2 sigma) / t_go,    t_go = e / v_max

(generated ``impact_angle_law``, ``derivations/baselines.py``).

Adaptation: the target is the stand-off point d_stop (+ stop_margin) in front
of the person, along their walking direction turned by beta, predicted over
the time to go (the same prediction as ours: generated ``standoff_point``,
``time_to_go``, ``predict_goal``): for a person walking straight that goal
moves slowly, near the law's own case. gamma_f faces the person (generated
``error_coordinates``). The speed is ``v_max cos(alpha)`` while the goal is
ahead (0 behind), since a unicycle, unlike a missile, may slow down; t_go is
kept above ``T`` so the law stays finite as e -> 0 (the safety stop acts first).
"""

import functools

import casadi as ca

from interception import generated as G
from interception.control import policy as _policy
from .interface import interceptor


@functools.cache
def law():
    names = ("xi1", "xi2", "vtx_R", "vty_R", "beta", "v_max", "d_stop", "stop_margin", "v_walk_min", "v_plan",
             "tau_max", "T", "reach_width", "view_limit")
    x = {n: ca.SX.sym(n) for n in names}
    g = _policy.predicted_goal(x)  # the same prediction as ours
    e, alpha, theta_e, sigma = g["e"], g["alpha"], g["theta_e"], g["sigma"]
    v, omega = G.impact_angle_law(e, alpha, sigma, x["v_max"], x["T"])
    return ca.Function("impact_angle_law", list(x.values()), [v, omega, _policy.APPROACH, e, alpha, theta_e, sigma],
                       list(x), ["v", "omega", "mode", "e", "alpha", "theta_e", "sigma"])


@functools.cache
def function():
    return interceptor("impact_angle", law())
