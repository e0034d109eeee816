"""The minimum-time oracle: how early any controller could arrive.

For a scenario, a free-final-time optimal-control problem that knows the
person's whole future path exactly: the unicycle of eq. (9) with the robot's
limits |v| <= v_max, |omega| <= omega_max, from the scenario's start pose, to
the arrival pose at the final time Tf:

* ``"pose"`` (the default): the robot stands at the arrival band's distance
  D = d_stop + stop_margin + e_switch + v_max T in front of the person, along
  their walking direction turned by beta, and faces them (for a person slower
  than v_walk_min, who has no walking direction, anywhere at D, facing them);
* ``"bound"``: the robot is within D of the person at an approach-angle error
  of at most ``metrics.ANGLE_TOLERANCE``, heading free. This is what counts as
  an interception (:mod:`~interception.simulation.metrics`), so no controller that
  intercepts can arrive earlier than this time (up to the oracle's own grid
  error, below 1 %).

On the way the robot keeps at least d_stop from the person (the safety rule
every controller obeys), at the grid nodes. The person's path enters the
problem as a casadi B-spline interpolant of the walker's own states sampled
every ``SAMPLE`` s (:meth:`walker.states`, the one definition of every walker,
analytic or recorded): the oracle sees the same person as the simulation.

Method: direct multiple shooting (RK4, N intervals of Tf / N, controls
piecewise constant), casadi ``Opti`` + ipopt, from several initial guesses of
Tf (and, for the arrival pose, from the solution of the relaxed problem if
none of them converges); the grid is refined (N doubled) until Tf changes by less than
``REFINE_TOLERANCE``. A solution is checked by simulating its controls through
the exact unicycle step (generated ``unicycle_step``): only a checked
solution is a certificate that the person can be reached. A failure to find
one is not a proof that they cannot be: ipopt is a local solver (only a
person that not even a robot driving straight at v_max could meet in time is
reported as proven out of reach).

Results are cached in ``~/.cache/interception/oracle`` (or
``$INTERCEPTION_CACHE/oracle``) under a hash of everything the problem depends on.
"""

import hashlib
import json
import os
import pathlib
from dataclasses import asdict, dataclass, field

import casadi as ca
import numpy as np

from interception import generated as G
from interception.simulation import metrics

#: Spacing of the walker's samples for the interpolant, s.
SAMPLE = 0.02
#: The grid is refined until the time changes by less than this fraction.
REFINE_TOLERANCE = 0.01
#: Intervals of the first grid, and the most tried.
N_START, N_MAX = 40, 320
#: A solution is certified when its controls, simulated exactly, end this close
#: to the arrival condition (m, rad).
CERTIFICATE_TOLERANCE = (0.01, np.deg2rad(0.5))
MODES = ("pose", "bound")
#: ipopt's iteration limit per solve (converging solves take up to ~160 here; a person
#: standing nearly still may need more: ETH Hotel's person 185 is solved with 600).
MAX_ITER = 300
#: Bump when the problem changes, so that cached results are recomputed.
VERSION = 4


@dataclass
class OracleResult:
    """The oracle's answer for one scenario."""

    scenario: str
    mode: str
    found: bool  #: ipopt converged from some initial guess
    certified: bool  #: the controls, simulated exactly, reach the arrival condition
    time_s: float | None  #: the minimum arrival time on the finest grid, s
    horizon_s: float  #: the latest allowed arrival (the episode's length), s
    intervals: int  #: N of the finest grid
    refinement: list = field(default_factory=list)  #: [(N, Tf), ...] of the refinement
    t: list = field(default_factory=list)  #: node times, s
    pose: list = field(default_factory=list)  #: robot (x, y, theta) at the nodes
    controls: list = field(default_factory=list)  #: (v, omega) over each interval
    certificate_error: list | None = None  #: (position m, angle rad) errors of the exact simulation
    message: str = ""
    #: proven unreachable: not even a robot driving straight at v_max meets the band within the horizon
    out_of_reach: bool = False

    @property
    def reached(self):
        """Whether a certified solution arrives within the episode (for a recorded person: before the track ends)."""
        return bool(self.certified and self.time_s is not None and self.time_s <= self.horizon_s + 1e-9)

    def as_dict(self):
        return asdict(self)


def band(config):
    """The arrival band's distance D: where the controller's safety stop acts, m."""
    return config.d_stop + config.stop_margin + config.e_switch + config.v_max * config.T


def _person(walker, horizon):
    """casadi interpolants of the person's position and velocity on [0, horizon]."""
    n = int(np.ceil(horizon / SAMPLE)) + 1
    grid = np.linspace(0.0, (n - 1) * SAMPLE, n)
    position, velocity = walker.states(grid)
    values = np.hstack([position, velocity])
    f = ca.interpolant("person", "bspline", [grid], values.ravel(order="C"))
    return f, grid, values


def _key(scenario, mode, horizon, grid_values):
    c = scenario.controller
    spec = {"version": VERSION, "mode": mode, "start": list(map(float, scenario.robot_start)),
            "v_max": c.v_max, "omega_max": c.omega_max, "band": band(c), "d_stop": c.d_stop, "beta": c.beta,
            "tolerance": float(metrics.ANGLE_TOLERANCE), "horizon": horizon, "sample": SAMPLE,
            "refine": REFINE_TOLERANCE, "n": [N_START, N_MAX], "max_iter": MAX_ITER}
    h = hashlib.sha256(json.dumps(spec, sort_keys=True).encode())
    h.update(np.round(grid_values, 9).tobytes())
    return h.hexdigest()[:32]


def cache_directory():
    """Where oracle results are kept: ``$INTERCEPTION_CACHE/oracle`` or ``~/.cache/interception/oracle``."""
    root = os.environ.get("INTERCEPTION_CACHE")
    root = pathlib.Path(root) if root else pathlib.Path.home() / ".cache" / "interception"
    return root / "oracle"


def solve(scenario, mode="pose", horizon=None, cache=True):
    """The minimum arrival time of ``scenario`` (see the module docstring).

    Parameters
    ----------
    scenario : Scenario
        Start pose, walker, limits (``scenario.controller``), episode length.
    mode : {"pose", "bound"}
        The exact arrival pose (facing, at beta), or the interception's own
        condition (within the angle tolerance, heading free).
    horizon : float, optional
        Latest arrival, s; the scenario's duration by default.
    cache : bool
        Read and write the result cache.

    Returns
    -------
    OracleResult
    """
    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    horizon = float(scenario.duration if horizon is None else horizon)
    if not np.isfinite(horizon) or horizon <= 0:
        raise ValueError(f"horizon must be a finite number > 0 s, got {horizon!r}")
    person, grid, values = _person(scenario.walker, horizon)
    path = cache_directory() / f"{_key(scenario, mode, horizon, values)}.json"
    if cache and path.exists():
        try:
            return OracleResult(**json.loads(path.read_text()))
        except (ValueError, TypeError):
            pass  # a damaged entry is recomputed
    result = _solve(scenario, mode, horizon, person, grid, values)
    if cache:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(result.as_dict()))
        tmp.replace(path)
    return result


def _walking(speed, c):
    """1 for a person walking at v_walk_min or faster, 0 below half of it, smooth
    between: a slower person has no walking direction (the controllers then
    approach along the line of sight, and the metrics define no approach angle)."""
    s = ca.fmin(ca.fmax((speed - c.v_walk_min / 2) / (c.v_walk_min / 2), 0), 1)
    return s ** 2 * (3 - 2 * s)


def _arrival(p, rx, ry, theta, c, mode):
    """The arrival conditions at Tf as casadi expressions: a list of (expression, low, high)."""
    px, py, vx, vy = p[0], p[1], p[2], p[3]
    speed = ca.sqrt(vx ** 2 + vy ** 2 + 1e-12)
    cb, sb = np.cos(c.beta), np.sin(c.beta)
    dx, dy = (cb * vx - sb * vy) / speed, (sb * vx + cb * vy) / speed  # walking direction turned by beta
    w = _walking(speed, c)
    D = band(c)
    ox, oy = rx - px, ry - py  # from the person to the robot
    r2 = ox ** 2 + oy ** 2
    if mode == "pose":
        return [(r2, D ** 2, D ** 2),
                (w * (ox * dy - oy * dx), 0, 0),  # on the walking direction (turned by beta) ...
                (ox * dx + oy * dy + (1 - w) * D, 0, ca.inf),  # ... in front of the person
                (ca.cos(theta) * oy - ca.sin(theta) * ox, 0, 0),  # heading parallel to the line of sight
                (-(ca.cos(theta) * ox + ca.sin(theta) * oy), 0, ca.inf)]  # and towards the person
    return [(r2, 0, D ** 2),
            (w * (ox * dx + oy * dy - ca.cos(metrics.ANGLE_TOLERANCE) * ca.sqrt(r2 + 1e-12)), 0, ca.inf)]


def _rk4(x, u, dt):
    def f(s):
        return ca.vertcat(u[0] * ca.cos(s[2]), u[0] * ca.sin(s[2]), u[1])
    k1 = f(x)
    k2 = f(x + dt / 2 * k1)
    k3 = f(x + dt / 2 * k2)
    k4 = f(x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _guesses(scenario, horizon, grid, values):
    """Initial guesses of Tf: a few multiples of the time a robot driving straight
    at v_max needs to meet the band, and late ones."""
    c = scenario.controller
    start = np.asarray(scenario.robot_start[:2], float)
    gap = np.hypot(*(values[:, :2] - start).T) - band(c)
    meet = grid[np.argmax(gap <= c.v_max * grid)] if np.any(gap <= c.v_max * grid) else 0.5 * horizon
    out = [f * max(meet, 0.5) for f in (1.1, 1.5, 2.2)] + [0.6 * horizon]
    return sorted({min(max(g, 0.2), horizon) for g in out})


def _problem(scenario, mode, horizon, person, N):
    c = scenario.controller
    opti = ca.Opti()
    X, U, Tf = opti.variable(3, N + 1), opti.variable(2, N), opti.variable()
    dt = Tf / N
    opti.minimize(Tf)
    opti.subject_to(X[:, 0] == ca.DM(scenario.robot_start))
    for k in range(N):
        opti.subject_to(X[:, k + 1] == _rk4(X[:, k], U[:, k], dt))
    opti.subject_to(opti.bounded(-c.v_max, U[0, :], c.v_max))
    opti.subject_to(opti.bounded(-c.omega_max, U[1, :], c.omega_max))
    opti.subject_to(opti.bounded(0.05, Tf, horizon))
    # Keep-out: never closer than d_stop at the nodes (after the start).
    for k in range(1, N + 1):
        p = person(k * dt)
        opti.subject_to((X[0, k] - p[0]) ** 2 + (X[1, k] - p[1]) ** 2 >= c.d_stop ** 2)
    for expression, low, high in _arrival(person(Tf), X[0, N], X[1, N], X[2, N], c, mode):
        if low == high:
            opti.subject_to(expression == low)
        elif np.isinf(high):
            opti.subject_to(expression >= low)
        else:
            opti.subject_to(opti.bounded(low, expression, high))
    # Converging solves take up to ~160 iterations here; a failing one stops at MAX_ITER.
    opti.solver("ipopt", {"print_time": False, "ipopt.print_level": 0, "ipopt.sb": "yes"},
                {"max_iter": MAX_ITER, "tol": 1e-9, "acceptable_tol": 1e-6})
    return opti, X, U, Tf


def _initial(scenario, values, grid, T0, N):
    """A straight-line guess: from the start to the person's position at T0."""
    start = np.asarray(scenario.robot_start, float)
    k = min(int(round(T0 / SAMPLE)), len(grid) - 1)
    goal = values[k, :2]
    s = np.linspace(0, 1, N + 1)
    xy = start[:2] + np.outer(s, goal - start[:2])
    heading = np.arctan2(*(goal - start[:2])[::-1])
    turn = np.angle(np.exp(1j * (heading - start[2])))
    theta = start[2] + turn * np.minimum(1.0, s * 4)
    X = np.vstack([xy.T, theta])
    U = np.vstack([np.full(N, min(np.hypot(*(goal - start[:2])) / T0, scenario.controller.v_max)),
                   np.zeros(N)])
    return X, U


def _one(scenario, mode, horizon, person, N, guess):
    opti, X, U, Tf = _problem(scenario, mode, horizon, person, N)
    X0, U0, T0 = guess
    opti.set_initial(X, X0)
    opti.set_initial(U, U0)
    opti.set_initial(Tf, T0)
    try:
        sol = opti.solve()
    except RuntimeError:
        return None
    return np.array(sol.value(X)), np.array(sol.value(U)).reshape(2, N), float(sol.value(Tf))


def _refine(X, U, N):
    """The solution on a grid of 2N intervals (controls repeated, states interpolated)."""
    s, s2 = np.linspace(0, 1, N + 1), np.linspace(0, 1, 2 * N + 1)
    return np.vstack([np.interp(s2, s, row) for row in X]), np.repeat(U, 2, axis=1)


def within_reach(scenario, grid, values):
    """Whether a robot driving straight at v_max from the start could be within the
    band of the person at some sample time (a necessary condition of any arrival: the
    distance falls by at most v_max per second); the samples are widened by how far
    both can move between them."""
    c = scenario.controller
    start = np.asarray(scenario.robot_start[:2], float)
    gap = np.hypot(*(values[:, :2] - start).T) - band(c)
    slack = (np.max(np.hypot(*values[:, 2:].T)) + c.v_max) * SAMPLE
    return bool(np.any(gap <= c.v_max * grid + slack))


def _solve(scenario, mode, horizon, person, grid, values, refine=True):
    N, best = N_START, None
    if not within_reach(scenario, grid, values):
        return OracleResult(scenario.name, mode, False, False, None, horizon, N, out_of_reach=True,
                            message="out of reach: not even a robot driving straight at v_max meets the band "
                                    "within the horizon")
    for T0 in _guesses(scenario, horizon, grid, values):
        X0, U0 = _initial(scenario, values, grid, T0, N)
        out = _one(scenario, mode, horizon, person, N, (X0, U0, T0))
        if out is not None and (best is None or out[2] < best[2]):
            best = out
    if best is None and mode == "pose":
        # From the relaxed problem's solution: it is often found where the exact pose is not.
        relaxed = _solve(scenario, "bound", horizon, person, grid, values, refine=False)
        if relaxed.found:
            X0, U0 = np.array(relaxed.pose).T, np.array(relaxed.controls).T
            best = _one(scenario, mode, horizon, person, N, (X0, U0, relaxed.time_s))
    result = OracleResult(scenario.name, mode, False, False, None, horizon, N)
    if best is None:
        result.message = (f"no solution found from {len(_guesses(scenario, horizon, grid, values))} initial guesses "
                          f"(not a proof that none exists)")
        return result
    refinement = [[N, best[2]]]
    while refine and N < N_MAX:
        X0, U0 = _refine(best[0], best[1], N)
        out = _one(scenario, mode, horizon, person, 2 * N, (X0, U0, best[2]))
        if out is None:
            break
        N, previous, best = 2 * N, best[2], out
        refinement.append([N, best[2]])
        if abs(best[2] - previous) <= REFINE_TOLERANCE * best[2]:
            break
    X, U, Tf = best
    result.found, result.time_s, result.intervals, result.refinement = True, Tf, N, refinement
    result.t = list(np.linspace(0, Tf, N + 1))
    result.pose, result.controls = X.T.tolist(), U.T.tolist()
    result.certificate_error = [float(e) for e in certificate_error(scenario, mode, U.T, Tf)]
    result.certified = bool(result.certificate_error[0] <= CERTIFICATE_TOLERANCE[0]
                            and result.certificate_error[1] <= CERTIFICATE_TOLERANCE[1])
    result.message = "certified" if result.certified else "the exact simulation misses the arrival condition"
    return result


def certificate_error(scenario, mode, controls, Tf):
    """Simulate ``controls`` ((N, 2), piecewise constant over Tf / N) through the
    exact unicycle step; returns how far the end is from the arrival condition:
    (position error m, angle error rad), and (inf, inf) if a control exceeds the limits
    or the path comes within d_stop of the person at a node (by more than the
    position tolerance: the problem sees the person through an interpolant)."""
    c = scenario.controller
    controls = np.asarray(controls, float)
    N = len(controls)
    if np.any(np.abs(controls[:, 0]) > c.v_max * (1 + 1e-6)) or \
            np.any(np.abs(controls[:, 1]) > c.omega_max * (1 + 1e-6)):
        return [float("inf"), float("inf")]
    dt = Tf / N
    pose = np.array(scenario.robot_start, float)
    positions, velocities = scenario.walker.states(dt * np.arange(N + 1))
    for k, (v, w) in enumerate(controls):
        pose = np.array([float(o) for o in G.unicycle_step(*pose, v, w, dt)])
        if np.hypot(*(pose[:2] - positions[k + 1])) < c.d_stop - CERTIFICATE_TOLERANCE[0]:
            return [float("inf"), float("inf")]
    p, vel = positions[-1], velocities[-1]
    speed = np.hypot(*vel)
    offset = pose[:2] - p
    r = float(np.hypot(*offset))
    los = np.arctan2(-offset[1], -offset[0])
    facing = float(abs(np.angle(np.exp(1j * (los - pose[2])))))
    D = band(c)
    if speed < c.v_walk_min:  # no walking direction: on the band (and facing the person)
        return [abs(r - D), facing] if mode == "pose" else [max(0.0, r - D), 0.0]
    direction = vel / speed
    cb, sb = np.cos(c.beta), np.sin(c.beta)
    direction = np.array([cb * direction[0] - sb * direction[1], sb * direction[0] + cb * direction[1]])
    if mode == "pose":
        return [float(np.hypot(*(offset - D * direction))), facing]
    angle = float(np.arccos(np.clip(offset @ direction / max(r, 1e-12), -1, 1)))
    return [max(0.0, r - D), max(0.0, angle - metrics.ANGLE_TOLERANCE)]


def path(result):
    """The oracle's path densely: the exact unicycle through its controls, (M, 3)."""
    if not result.found:
        return np.zeros((0, 3))
    pose = np.array(result.pose[0], float)
    out = [pose]
    dt = result.time_s / result.intervals
    for v, w in result.controls:
        for _ in range(4):
            pose = np.array([float(o) for o in G.unicycle_step(*pose, v, w, dt / 4)])
            out.append(pose)
    return np.array(out)
