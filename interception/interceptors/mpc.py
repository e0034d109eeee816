"""A model predictive interceptor: casadi + ipopt, receding horizon over the unicycle.

At each solve, in the robot's frame (the robot at the origin, facing x):

* the goal is the point ours aims at: the stand-off point d_stop (+
  stop_margin) in front of the person along their walking direction turned by
  beta, predicted over the time to go (generated ``standoff_point``,
  ``time_to_go``, ``predict_goal``: the same prediction as ours), with the
  desired final heading sigma that faces the person;
* the decision variables are the commands (v_k, omega_k) over ``STEPS``
  intervals of ``DT`` s (a 3 s horizon), bounded by v in [0, v_max] and
  |omega| <= omega_max; the poses follow by the exact unicycle step (generated
  ``unicycle_step``, single shooting: a small NLP with box constraints only);
* the cost is the squared distance to the goal plus ``CROSS`` times the
  squared distance from the approach line (the line through the goal along
  sigma: arriving on it is arriving from the specified angle), summed over the
  horizon, the same at the end times ``TERMINAL``, the heading error at the
  end, and small weights on omega^2 and on changes of v.

The approach angle is a cost, not a constraint: the problem is always
feasible. The solver is ipopt (exact Hessian by casadi's AD), warm-started
from the previous solution shifted by one solve period, at most
``MAX_ITER`` iterations. The MPC solves every ``every`` control steps (the
command is held in between; the envelope, with the safety stop, still acts at
every step). When ipopt does not converge, or the solve takes longer than the
solve period (``every`` T), the controller falls back to stop-and-face (v = 0,
turn towards the person by the switch law) for that step and counts it.

Why plain casadi and not do-mpc: the problem is one small NLP whose
parameters change each step; ``nlpsol`` with a parameter vector is built once
and called with a warm start, without a modelling layer between (do-mpc adds
its own model and estimator structure, which the controller here does not use).
"""

import time

import casadi as ca
import numpy as np

from interception import generated as G
from interception.control import policy as _policy
from .interface import Controller, envelope_function

#: Horizon: intervals and their length, s.
STEPS, DT = 15, 0.2
#: Weights: off the approach line, the end of the horizon, the final heading, omega^2, changes of v.
CROSS, TERMINAL, HEADING, R_OMEGA, R_DV = 4.0, 5.0, 4.0, 0.05, 0.5
#: ipopt's iteration limit per solve.
MAX_ITER = 40
#: Control steps per solve by default: 10 Hz at T = 0.02 s, to keep a comparison's cost down (a solve
#: takes a few ms of CPU, so ``every=1``, at the control rate, fits too: see the book's comparison).
EVERY = 5


def goal_function():
    """The goal (g1, g2) in F_R and the desired heading sigma, from the estimate:
    the same prediction as ours (module docstring)."""
    names = ("xi1", "xi2", "vtx_R", "vty_R", "beta", "d_stop", "stop_margin", "v_walk_min", "v_plan", "tau_max", "reach_width",
             "view_limit")
    x = {n: ca.SX.sym(n) for n in names}
    g = _policy.predicted_goal(x)
    g1, g2, sigma, bearing, sigma_now, vt_now = (g[n] for n in ("xs1", "xs2", "sigma", "bearing", "sigma_now",
                                                                "vt_now"))
    return ca.Function("mpc_goal", list(x.values()), [g1, g2, sigma, bearing, sigma_now, vt_now], list(x),
                       ["g1", "g2", "sigma", "bearing", "sigma_now", "vt_now"])


def solver(steps=STEPS, dt=DT, max_iter=MAX_ITER):
    """The NLP as an ipopt ``nlpsol``: variables (v_0, omega_0, ..., v_H-1, omega_H-1),
    parameters (g1, g2, sigma, v_prev)."""
    w = ca.SX.sym("w", 2 * steps)
    p = ca.SX.sym("p", 4)
    g1, g2, sigma, v_prev = ca.vertsplit(p)
    cs, sn = ca.cos(sigma), ca.sin(sigma)
    x, y, th = ca.SX(0), ca.SX(0), ca.SX(0)
    cost, v_last = 0, v_prev
    for k in range(steps):
        v, om = w[2 * k], w[2 * k + 1]
        x, y, th = G.unicycle_step(x, y, th, v, om, dt)
        dx, dy = x - g1, y - g2
        cross = -sn * dx + cs * dy
        weight = TERMINAL if k == steps - 1 else 1.0
        cost += weight * (dx ** 2 + dy ** 2 + CROSS * cross ** 2) + R_OMEGA * om ** 2 + R_DV * (v - v_last) ** 2
        v_last = v
    cost += HEADING * (1 - ca.cos(th - sigma))
    options = {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes", "ipopt.max_iter": max_iter,
               "ipopt.tol": 1e-6, "ipopt.acceptable_tol": 1e-4, "ipopt.warm_start_init_point": "yes"}
    return ca.nlpsol("mpc", "ipopt", {"x": w, "p": p, "f": cost}, options)


class MPCController(Controller):
    """The MPC in a robot's control loop (the interface of :class:`~interception.InterceptionController`).

    Parameters
    ----------
    config : ControllerConfig
        Limits, stand-off, beta, T; the prediction's v_plan and tau_max.
    every : int
        Control steps per solve (the command is held in between).
    realtime : bool
        Count a solve that takes longer than ``every`` T as late and fall back.
    fail : callable, optional
        ``fail(k) -> bool`` at solve k: force a failure (tests inject them).
    clock : callable
        Seconds, for the solve time: by default the CPU time of this process
        (``time.process_time``), which is the solve's own cost; on a shared
        machine the wall clock (``time.perf_counter``) also counts the time
        other processes hold the cores, on the robot's own computer the two agree.
    """

    def __init__(self, config, every=EVERY, realtime=True, fail=None, clock=time.process_time):
        if int(every) != every or every < 1:
            raise ValueError(f"every must be a whole number >= 1, got {every!r}")
        self.every, self.realtime, self.fail, self.clock = int(every), realtime, fail, clock
        self._solver = _cached_solver()
        self._goal = _cached_goal()
        self._envelope = envelope_function()
        self.solve_times, self.fallbacks, self.failures, self.late = [], 0, 0, 0
        super().__init__(self._envelope, config)

    def reset(self):
        super().reset()
        self._w = np.zeros(2 * STEPS)
        self._lam = np.zeros(2 * STEPS)
        self._held = None
        self._k = 0
        self._solves = 0

    def _solve(self, x):
        goal = self._goal.call({n: x[n] for n in self._goal.name_in()})
        g1, g2, sigma = (float(goal[n]) for n in ("g1", "g2", "sigma"))
        c = self.config
        lbx = np.tile([0.0, -c.omega_max], STEPS)
        ubx = np.tile([c.v_max, c.omega_max], STEPS)
        w0 = np.clip(self._w, lbx, ubx)
        start = self.clock()
        sol = self._solver(x0=w0, p=[g1, g2, sigma, self._last[0]], lbx=lbx, ubx=ubx, lam_x0=self._lam)
        elapsed = self.clock() - start
        self.solve_times.append(elapsed)
        ok = self._solver.stats()["return_status"] in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
        injected = self.fail is not None and self.fail(self._solves)
        self._solves += 1
        late = self.realtime and elapsed > self.every * c.T
        if not ok or injected:
            self.failures += 1
        elif late:
            self.late += 1
        if not ok or injected or late:
            self.fallbacks += 1
            self._w = np.zeros(2 * STEPS)
            self._lam = np.zeros(2 * STEPS)
            return None
        w = np.array(sol["x"]).ravel()
        # Warm start: shifted by one solve period (the horizon's intervals are DT long).
        shift = max(1, int(round(self.every * c.T / DT))) if self.every * c.T >= DT else 0
        self._w = np.concatenate([w[2 * shift:], np.tile(w[-2:], shift)]) if shift else w
        self._lam = np.array(sol["lam_x"]).ravel()
        return float(w[0]), float(w[1]), _policy.APPROACH

    def __call__(self, xi1, xi2, vtx_R, vty_R, **extra):
        x = {**self._parameters, **self.inputs(float(xi1), float(xi2), float(vtx_R), float(vty_R), **extra),
             "xi1": float(xi1), "xi2": float(xi2), "vtx_R": float(vtx_R), "vty_R": float(vty_R)}
        if self._stopped:
            raw = (0.0, 0.0, _policy.APPROACH)  # latched: the envelope turns to face the person
        elif self._k % self.every == 0 or self._held is None:
            raw = self._solve(x)
            if raw is None:  # stop and face the person
                goal = self._goal.call({n: x[n] for n in self._goal.name_in()})
                omega = float(G.switch_law(goal["bearing"], goal["sigma_now"], goal["vt_now"], x["k1"]))
                raw = (0.0, omega, _policy.SETTLE)
                self._held = None
            else:
                self._held = raw
        else:
            raw = self._held
        self._k += 1
        out = self._envelope.call({**{n: x[n] for n in self._envelope.name_in() if n in x},
                                   "v_raw": raw[0], "omega_raw": raw[1], "mode_raw": raw[2]})
        out.update(e=np.nan, alpha=np.nan, theta_e=np.nan, sigma=np.nan)
        return self._command(out, x)

    def timing(self):
        """The solve times against the solve period: median, p99, max, p95 (s), the period, and the fallbacks."""
        t = np.array(self.solve_times)
        stats = {"solves": int(t.size), "period_s": self.every * self.config.T, "fallbacks": self.fallbacks,
                 "failures": self.failures, "late": self.late}
        if t.size:
            stats.update(median_s=float(np.median(t)), p99_s=float(np.percentile(t, 99)), max_s=float(t.max()),
                         p95_s=float(np.percentile(t, 95)))
        return stats


_CACHE = {}


def _cached_solver():
    if "solver" not in _CACHE:
        _CACHE["solver"] = solver()
    return _CACHE["solver"]


def _cached_goal():
    if "goal" not in _CACHE:
        _CACHE["goal"] = goal_function()
    return _CACHE["goal"]
