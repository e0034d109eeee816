"""The turning walker at run time: its filter pieces and the time to go over an arc.

Every formula is a generated function (``turn_*``, derived in
``derivations/turning.py``; the gap, its rate bound and the least-lag
criterion of the horizons in ``derivations/turning_horizon.py``); this module
arranges their scalar outputs into matrices, embeds the constant-velocity
model of eq. (7) in the turning walker's state, and builds the horizons over
a turn, which have no closed form, as a fixed sequence of steps on those
functions (how many, and the clamps: the iteration, not a formula).

State order: x = [v_tx^R, v_ty^R, xi1, xi2, omega_t].
"""

import functools

import casadi as ca

from interception.estimation import ekf_step
from interception import generated as G

#: The models of the person's motion on the turning walker's state.
MODELS = ("cv", "ct")
_MEASURE_JACOBIAN = {"range-bearing": "turn_measure_range_bearing_jacobian",
                     "cartesian": "turn_measure_position_jacobian"}


@functools.cache
def predict_function(model="ct"):
    """(x, v, omega, T, q, q_omega) -> (x_next, F, Q) on the 5-state.

    ``"ct"``: the coordinated turn (``turn_step``, its Jacobian, ``turn_process_noise``).
    ``"cv"``: the derived eq. (7) (``relative_step``) on the first four states: a
    person who walks straight. The turn rate is carried unchanged and unused, so
    that an IMM mixing the two keeps its belief about the turn rate: a straight
    model that set it to 0 with no uncertainty would pull the turning model's
    turn rate to 0 at every mixing, and it could not learn a turn.
    """
    x = ca.SX.sym("x", 5)
    v, omega, T, q, q_omega = (ca.SX.sym(n) for n in ("v", "omega", "T", "q", "q_omega"))
    if model == "ct":
        args = [*ca.vertsplit(x), v, omega, T]
        x_next = ca.vertcat(*G.turn_step(*args))
        F = ekf_step._rows(G.turn_step_jacobian(*args), 5, 5)
        Q = ekf_step._rows(G.turn_process_noise(T, q, q_omega), 5, 5)
    elif model == "cv":
        x_cv, F_cv, Q_cv = ekf_step.predict_function("derived")(x[:4], v, omega, T, q)
        x_next = ca.vertcat(x_cv, x[4])
        F = ca.diagcat(F_cv, ca.SX.eye(1))
        Q = ca.diagcat(Q_cv, ca.SX(1, 1))
    else:
        raise ValueError(f"model must be one of {', '.join(MODELS)}, got {model!r}")
    return ekf_step._function(f"turn_predict_{model}", [x, v, omega, T, q, q_omega], [x_next, F, Q],
                              ["x", "v", "omega", "T", "q", "q_omega"], ["x_next", "F", "Q"])


@functools.cache
def innovation_function(measurement="range-bearing"):
    """(x, z, noise or R) -> (h, H, R, y) on the 5-state: eq. (7)'s measurement
    (the turn rate is not seen), its Jacobian with a zero column, the residual."""
    x, z = ca.SX.sym("x", 5), ca.SX.sym("z", 2)
    rb = measurement == "range-bearing"
    noise = ca.SX.sym("noise", 3) if rb else ca.SX.sym("R_in", 2, 2)
    h, _, R, y = ekf_step.innovation_function(measurement)(x[:4], z, noise)
    H = ekf_step._rows(G.load(_MEASURE_JACOBIAN[measurement])(*ca.vertsplit(x)), 2, 5)
    return ekf_step._function(f"turn_innovation_{measurement.replace('-', '_')}", [x, z, noise], [h, H, R, y],
                              ["x", "z", "noise" if rb else "R_in"], ["h", "H", "R", "y"])


#: Safe steps and safeguarded Newton steps of :func:`arc_time_to_go`.
SAFE_STEPS, NEWTON_STEPS = 16, 32
#: A Newton step is at least the safe step and at most this many times it.
NEWTON_CAP = 12.0


@functools.cache
def arc_time_to_go(safe_steps=SAFE_STEPS, newton_steps=NEWTON_STEPS):
    """The time to go over an arc, as one casadi Function.

    ``(xi1, xi2, vtx_R, vty_R, omega_t, v_max, tau_max) -> tau``: the smallest
    tau in [0, tau_max] at which a robot leaving now at v_max can be where a
    point starting at xi, moving at v_t^R and turning at omega_t, is (a root of
    the generated ``turn_meeting_residual``); tau_max when there is none. With
    omega_t = 0 it is ``time_to_go``.

    The gap g(tau) = |p(tau)| - v_max tau between the point p (``turn_predict``)
    and the robot's reach (``turn_gap``) changes at most at L = |v_t^R| + v_max
    (``turn_gap_rate_bound`` with s = xi), so g has no root before tau + g(tau) / L. From tau = 0, ``safe_steps`` such steps
    approach the first root from below, never passing it (also for a person
    faster than the robot, who can be caught only during a window); then
    ``newton_steps`` Newton steps on g, each at least the safe step and at most
    ``NEWTON_CAP`` times it, converge quadratically where the root is simple.
    Every step is a continuous function of the inputs, so tau is too; the cost
    is fixed, so that it runs inside any casadi graph (the batch engine's).
    A Newton step that went past the root steps back.

    Measured (``tests/test_turning.py``): with omega_t = 0, within 1e-5 s of the
    closed form ``time_to_go`` on random scenes with people slower and faster
    than the robot; with a turn, within the 5e-4 s resolution of a dense scan
    for the first root.
    """
    names = ["xi1", "xi2", "vtx_R", "vty_R", "omega_t", "v_max", "tau_max"]
    xi1, xi2, v1, v2, w, v_max, tau_max = (ca.SX.sym(n) for n in names)
    L = G.turn_gap_rate_bound(xi1, xi2, v1, v2, w, xi1, xi2, v_max)
    tau = _first_meeting(lambda tau_: G.turn_predict(xi1, xi2, v1, v2, w, tau_), v_max, tau_max, L,
                         safe_steps, newton_steps)
    return ca.Function("arc_time_to_go", [xi1, xi2, v1, v2, w, v_max, tau_max], [tau], names, ["tau"])


@functools.cache
def fade_time_to_go(safe_steps=SAFE_STEPS, newton_steps=NEWTON_STEPS):
    """The time to go to a point fixed in the walking frame of a person whose turn fades.

    ``(xi1, xi2, vtx_R, vty_R, omega_t, lambda_turn, s1, s2, v_max, tau_max) -> tau``:
    as :func:`arc_time_to_go`, for the stand-off point s of a person at xi
    turning at omega_t exp(-lambda_turn u) (the generated ``fade_predict``).
    The point's speed is at most |v_t^R| + |omega_t| |s - xi|, which bounds
    the rate of the gap (``turn_gap_rate_bound``). With omega_t = 0 it is the
    time to go of eq. (8).
    """
    names = ["xi1", "xi2", "vtx_R", "vty_R", "omega_t", "lambda_turn", "s1", "s2", "v_max", "tau_max"]
    xi1, xi2, v1, v2, w, lam, s1, s2, v_max, tau_max = (ca.SX.sym(n) for n in names)
    L = G.turn_gap_rate_bound(xi1, xi2, v1, v2, w, s1, s2, v_max)
    tau = _first_meeting(lambda tau_: G.fade_predict(xi1, xi2, v1, v2, w, lam, s1, s2, tau_)[:4], v_max, tau_max,
                         L, safe_steps, newton_steps)
    return ca.Function("fade_time_to_go", [xi1, xi2, v1, v2, w, lam, s1, s2, v_max, tau_max], [tau], names, ["tau"])


def _first_meeting(point, v_max, tau_max, L, safe_steps, newton_steps):
    """The first tau in [0, tau_max] with |p(tau)| = v_max tau, on casadi symbols:
    ``point(tau)`` gives (p1, p2, u1, u2), the point and its velocity; ``L`` bounds
    the rate of the gap ``turn_gap`` (see :func:`arc_time_to_go`)."""
    tau = ca.SX(0)
    for k in range(safe_steps + newton_steps):
        g, dg = G.turn_gap(*point(tau), v_max, tau)
        if k < safe_steps:
            step = ca.fmax(g, 0) / L
        else:  # also back, if a step went past the root
            step = g / ca.fmax(-dg, L / NEWTON_CAP)
        tau = ca.fmin(ca.fmax(tau + step, 0), tau_max)
    return tau


#: Newton steps of the least-lag time in :func:`arc_goal_horizon` and :func:`fade_goal_horizon`.
LAG_STEPS = 8
#: A meeting is found where the gap at the time to go is below this, m.
MET = 1e-6


def _least_lag(point, v_max, tau_max, steps=LAG_STEPS):
    """The horizon at which the robot falls least behind per unit time, on casadi symbols.

    The stationary point of f(tau) / tau, f = |p(tau)|^2 - (v_max tau)^2 (the
    criterion of ``derivations/prediction.py``'s ``least_lag_time``): the
    root of k(tau) = 2 tau p.p' - |p|^2 - (v_max tau)^2 (``least_lag_criterion``,
    which also gives the lag f / tau), which for a point moving straight is
    a2 tau^2 - a0 and gives sqrt(a0 / a2). From that closed form for the
    point's present velocity (``least_lag_start``), ``steps`` Newton steps on
    k (k' by casadi's differentiation of the graph), each kept in
    [1e-3 tau_max, tau_max]. Returns (tau, f(tau) / tau)."""
    t = ca.SX.sym("t")
    k, lag = G.least_lag_criterion(*point(t), v_max, t)
    dk = ca.jacobian(k, t)
    tau = G.least_lag_start(*point(ca.SX(0)), v_max, tau_max)
    for _ in range(steps):
        kk, dd = ca.substitute([k, dk], [t], [tau])
        # k' = 2 tau (|p'|^2 + p.p'' - v_max^2) > 0 near the minimum; elsewhere stay put
        step = ca.if_else(dd > 0, -kk / ca.fmax(dd, 1e-12), 0)
        tau = ca.fmin(ca.fmax(tau + step, 1e-3 * tau_max), tau_max)
    return tau, ca.substitute(lag, t, tau)


def _goal_time(point, v_max, tau_max, L):
    """The continuous horizon over a turn: the first meeting where there is one
    (found, or the lag's minimum <= 0: the robot can be there, at the latest
    at that minimum; the search's result, tau_max for a meeting beyond it),
    else the least-lag time. On the boundary, where the meeting is a double
    root, the two agree: the double root is the lag's minimum, 0. Near it the
    search converges slowly (from below), hence the test on the lag too."""
    met_at = _first_meeting(point, v_max, tau_max, L, SAFE_STEPS, NEWTON_STEPS)
    met = G.turn_gap(*point(met_at), v_max, met_at)[0] <= MET
    lag_at, lag = _least_lag(point, v_max, tau_max)
    return ca.if_else(ca.logic_or(met, lag <= 0), met_at, lag_at)


@functools.cache
def arc_goal_horizon():
    """The continuous horizon over an arc: :func:`arc_time_to_go`'s arguments and
    result where a meeting exists within tau_max, else the least-lag time
    (:func:`_least_lag`); with omega_t = 0 the generated ``goal_horizon``."""
    names = ["xi1", "xi2", "vtx_R", "vty_R", "omega_t", "v_max", "tau_max"]
    xi1, xi2, v1, v2, w, v_max, tau_max = (ca.SX.sym(n) for n in names)
    L = G.turn_gap_rate_bound(xi1, xi2, v1, v2, w, xi1, xi2, v_max)
    tau = _goal_time(lambda tau_: G.turn_predict(xi1, xi2, v1, v2, w, tau_), v_max, tau_max, L)
    return ca.Function("arc_goal_horizon", [xi1, xi2, v1, v2, w, v_max, tau_max], [tau], names, ["tau"])


@functools.cache
def fade_goal_horizon():
    """The continuous horizon to the stand-off point of a person whose turn fades:
    :func:`fade_time_to_go`'s arguments, the first meeting where there is one
    within tau_max, else the least-lag time (:func:`_least_lag`)."""
    names = ["xi1", "xi2", "vtx_R", "vty_R", "omega_t", "lambda_turn", "s1", "s2", "v_max", "tau_max"]
    xi1, xi2, v1, v2, w, lam, s1, s2, v_max, tau_max = (ca.SX.sym(n) for n in names)
    L = G.turn_gap_rate_bound(xi1, xi2, v1, v2, w, s1, s2, v_max)
    tau = _goal_time(lambda tau_: G.fade_predict(xi1, xi2, v1, v2, w, lam, s1, s2, tau_)[:4], v_max, tau_max, L)
    return ca.Function("fade_goal_horizon", [xi1, xi2, v1, v2, w, lam, s1, s2, v_max, tau_max], [tau], names,
                       ["tau"])
