"""A turn that fades: the derivation, the generated prediction against
independent computations, the time to go and the continuous horizon over a
turn, and the goal in the policy and the closed loop.

``fade_predict`` is also compared with its sympy expression in
``test_generated.py`` (every catalog entry is).
"""

import math

import mpmath
import numpy as np
import pytest
import sympy as sp

from derivations import fading as fd
from derivations.symbols import tau
from interception import generated as G
from interception.estimation import turning as tn
from interception.control.controller import MAX_TURN_FADE, ControllerConfig

RNG = np.random.default_rng(21)


def _fade(*args):
    return np.array([float(o) for o in G.fade_predict(*args)])


# ---------------------------------------------------------------- derivation
def test_fade_is_the_mean_of_the_decay_and_its_derivative():
    z = sp.Symbol("z", positive=True)
    closed = (1 - sp.exp(-z)) / z
    assert fd.fade(z).closed_form() == closed
    assert sp.simplify(sp.diff(fd.fade(z), z).subs(fd.fade(z), closed) - sp.diff(closed, z)) == 0
    assert sp.limit(closed, z, 0) == 1 and fd.fade(sp.S.Zero) == 1


def test_heading_change_integrates_the_fading_turn_rate():
    u = sp.Symbol("u", nonnegative=True)
    phi = fd.heading_change(tau).replace(fd.fade, lambda z: (1 - sp.exp(-z)) / z)
    assert sp.simplify(sp.diff(phi, tau) - fd.turn_rate_after) == 0
    lam = sp.Symbol("lam", positive=True)  # lambda = 0 is F(0) = 1, the coordinated turn's omega_t tau
    total = sp.integrate(fd.turn_rate_after.subs({tau: u, fd.fade_rate: lam}), (u, 0, tau))
    assert sp.simplify(total - phi.subs(fd.fade_rate, lam)) == 0
    assert fd.heading_change(tau).subs(fd.fade_rate, 0) == fd.omega_t * tau


@pytest.mark.parametrize("z", [0.0, 1e-12, 1e-5, 0.005, 0.0099, 0.0101, 0.3, 5.0, 80.0])
def test_fade_generated_near_and_far_from_zero(z):
    """The generated prediction's fading turn against mpmath: a person at the origin, unit speed,
    omega_t = 1, lambda tau = z (the quadrature's nodes sample F near and far from 0)."""
    h = 2.0
    lam = z / h
    with mpmath.workdps(40):
        def heading(u):
            return u if lam == 0 else (1 - mpmath.exp(-lam * u)) / lam
        exact = mpmath.cos(heading(h)), mpmath.sin(heading(h))
    got = _fade(0, 0, 1, 0, 1.0, lam, 0, 0, h)
    np.testing.assert_allclose(got[4:], [float(q) for q in exact], rtol=0, atol=1e-15)


# ---------------------------------------------------------------- the prediction
def test_without_turn_the_person_is_eq8_exactly():
    """omega_t = 0: the person's predicted position is predict_goal's, bit for bit, for any fade."""
    for _ in range(200):
        xi, v = RNG.uniform(-10, 10, 2), RNG.uniform(-2, 2, 2)
        lam, h = RNG.choice([0.0, RNG.uniform(0, 5)]), RNG.uniform(0, 10)
        got = _fade(*xi, *v, 0.0, lam, *xi, h)
        assert got[0] == float(G.predict_goal(*xi, *v, h)[0]) and got[1] == float(G.predict_goal(*xi, *v, h)[1])
        np.testing.assert_array_equal(got[2:4], v)
        np.testing.assert_array_equal(got[4:], v)
        s = xi + RNG.uniform(-1, 1, 2)  # a stand-off point moves with the person
        np.testing.assert_allclose(_fade(*xi, *v, 0.0, lam, *s, h)[:2], [float(o) for o in G.predict_goal(*s, *v, h)],
                                   rtol=0, atol=1e-12)


def test_without_fade_it_is_the_coordinated_turn():
    """lambda = 0: the arc of turn_predict, to the 8-point rule's accuracy (turns up to 3 rad)."""
    worst = 0.0
    for _ in range(300):
        xi, v = RNG.uniform(-10, 10, 2), RNG.uniform(-2, 2, 2)
        h = RNG.uniform(0, 10)
        w = RNG.uniform(-3, 3) / max(h, 1e-9)
        got = _fade(*xi, *v, w, 0.0, *xi, h)
        arc = np.array([float(o) for o in G.turn_predict(*xi, *v, w, h)])
        np.testing.assert_allclose(got[4:], arc[2:], rtol=0, atol=1e-14)
        worst = max(worst, np.max(np.abs(got[:2] - arc[:2])))
    assert worst < 1e-9


#: The 8-point rule's error in the position, m, against mpmath's adaptive quadrature, by the
#: longest horizon (s): (the largest |omega_t|, rad/s; the bound). Measured: 1.2e-7 m at most up
#: to 4 s at 1 rad/s (lambda <= 2 1/s); 2.5e-4 m up to 10 s at 1.5 rad/s, turns of up to 15 rad:
#: far below what the goal needs.
QUADRATURE = {4.0: (1.0, 1e-6), 10.0: (1.5, 1e-3)}


@pytest.mark.parametrize("longest", sorted(QUADRATURE))
def test_position_is_the_integral_of_the_velocity(longest):
    """Against mpmath's adaptive quadrature of R(phi(u)) v_t^R, up to the horizon ``longest``."""
    rate, bound = QUADRATURE[longest]
    for _ in range(40):
        xi, v = RNG.uniform(-5, 5, 2), RNG.uniform(-1, 1, 2)
        w, lam, h = RNG.uniform(-rate, rate), RNG.uniform(0, 2), RNG.uniform(0, longest)
        with mpmath.workdps(30):
            def phi(u):
                return w * u if lam == 0 else w * (1 - mpmath.exp(-lam * u)) / lam

            p = [xi[0] + mpmath.quad(lambda u: mpmath.cos(phi(u)) * v[0] - mpmath.sin(phi(u)) * v[1], [0, h]),
                 xi[1] + mpmath.quad(lambda u: mpmath.sin(phi(u)) * v[0] + mpmath.cos(phi(u)) * v[1], [0, h])]
        np.testing.assert_allclose(_fade(*xi, *v, w, lam, *xi, h)[:2], [float(q) for q in p], rtol=0,
                                   atol=bound)


def test_standoff_point_turns_with_the_person():
    """The stand-off point keeps its offset in the walking frame, and its velocity is the
    derivative of its position (central differences)."""
    for _ in range(100):
        xi, v = RNG.uniform(-5, 5, 2), RNG.uniform(-1.5, 1.5, 2)
        s = xi + RNG.uniform(-1.5, 1.5, 2)
        w, lam, h = RNG.uniform(-1, 1), RNG.uniform(0, 2), RNG.uniform(0.01, 6)
        got = _fade(*xi, *v, w, lam, *s, h)
        person = _fade(*xi, *v, w, lam, *xi, h)
        phi = w * h * (1.0 if lam == 0 else -math.expm1(-lam * h) / (lam * h))
        R = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
        np.testing.assert_allclose(got[:2] - person[:2], R @ (s - xi), atol=1e-12)
        np.testing.assert_allclose(got[4:], R @ v, atol=1e-12)
        d = 1e-5
        rate = (_fade(*xi, *v, w, lam, *s, h + d)[:2] - _fade(*xi, *v, w, lam, *s, h - d)[:2]) / (2 * d)
        # (the exact velocity against the rule's position differentiated: the rate of its error, 1.5e-6 m/s)
        np.testing.assert_allclose(got[2:4], rate, atol=1e-5)


def test_the_turn_ends_at_omega_over_lambda():
    """Long after, the person walks straight on, turned by omega_t / lambda in all."""
    w, lam = 0.8, 0.5
    got = _fade(3, 1, 1.0, 0.0, w, lam, 3, 1, 60.0)
    np.testing.assert_allclose(got[4:], [math.cos(w / lam), math.sin(w / lam)], atol=1e-12)


# ---------------------------------------------------------------- time to go and the continuous horizon
FADE_TTG, FADE_GOAL, ARC_GOAL = tn.fade_time_to_go(), tn.fade_goal_horizon(), tn.arc_goal_horizon()


def _scene(rng):
    return rng.uniform(-10, 10, 2), rng.uniform(-1.5, 1.5, 2), rng.uniform(0.3, 1.5)


def test_without_turn_the_horizons_are_the_closed_forms():
    rng = np.random.default_rng(3)
    for _ in range(500):
        xi, u, vm = _scene(rng)
        lam = rng.uniform(0, 3)
        assert abs(float(FADE_TTG(*xi, *u, 0.0, lam, *xi, vm, 10.0)) - float(G.time_to_go(*xi, *u, vm, 10.0))) < 1e-5
        closed = float(G.goal_horizon(*xi, *u, vm, 10.0))
        assert abs(float(FADE_GOAL(*xi, *u, 0.0, lam, *xi, vm, 10.0)) - closed) < 1e-6
        assert abs(float(ARC_GOAL(*xi, *u, 0.0, vm, 10.0)) - closed) < 1e-6


def test_fade_time_to_go_is_the_first_meeting():
    """Against a dense scan (5e-4 s) of the gap |p(tau)| - v_max tau for the first meeting."""
    grid = np.linspace(0.0, 10.0, 20001)
    mapped = G.fade_predict.map(grid.size)
    rng = np.random.default_rng(4)
    for _ in range(150):
        xi, u, vm = _scene(rng)
        s = xi + rng.uniform(-1, 1, 2)
        w, lam = rng.uniform(-1.5, 1.5), rng.uniform(0, 2)
        got = float(FADE_TTG(*xi, *u, w, lam, *s, vm, 10.0))
        out = np.array(mapped(*(np.full(grid.size, q) for q in (*xi, *u, w, lam, *s)), grid))
        gap = np.hypot(out[0], out[1]) - vm * grid
        first = grid[np.argmax(gap <= 0)] if (gap <= 0).any() else 10.0
        assert got == pytest.approx(first, abs=5e-4 + 1e-9)


def test_continuous_horizon_has_no_leap_where_the_meeting_vanishes():
    """A person faster than the robot whose turn fades, moved across the set where a meeting
    exists: the time to go leaps to tau_max, the continuous horizon moves on in small steps."""
    v, w, lam, vm = np.array([-1.2, 0.3]), 0.4, 0.8, 0.8
    xs = np.linspace(1.0, 10.0, 1501)
    ttg = np.array([float(FADE_TTG(x, 1.0, *v, w, lam, x, 1.0, vm, 10.0)) for x in xs])
    goal = np.array([float(FADE_GOAL(x, 1.0, *v, w, lam, x, 1.0, vm, 10.0)) for x in xs])
    assert np.max(np.abs(np.diff(ttg))) > 5.0  # the leap (the scene does cross the boundary)
    assert (ttg < 10).any() and (ttg == 10).any()
    # the step of x is 6 mm; near the boundary the meeting time has a square-root slope (a double
    # root): 0.09 s here. 100 times finer around the largest step, 0.020 s remains, where the
    # search meets the double root (it converges slowly there); the leap it replaces is 8.2 s.
    # (Before the lag's minimum was also tested, a search that had not converged there leapt to
    # tau_max within that interval.)
    steps = np.abs(np.diff(goal))
    assert np.max(steps) < 0.15
    k = int(np.argmax(steps))
    fine = np.linspace(xs[k], xs[k + 1], 101)
    refined = np.array([float(FADE_GOAL(x, 1.0, *v, w, lam, x, 1.0, vm, 10.0)) for x in fine])
    assert np.max(np.abs(np.diff(refined))) < 0.03
    met = ttg < 10.0
    np.testing.assert_allclose(goal[met], ttg[met], atol=1e-9)  # the meeting time wherever it exists


@pytest.mark.parametrize("args", [(0, 0, 0, 0, 0, 0, 0, 0, 1, 10), (0, 0, 1.3, 0, 0.5, 0.3, 0, 0, 0.8, 10),
                                  (5, 0, 0, 0, 3, 10, 4, 0, 1, 10), (5, 0, 1e-300, 0, 1e-300, 0, 5, 0, 1e-9, 1e-9),
                                  (50, -50, 3, 3, -5, 1e-3, 49, -50, 1e-3, 1e3)])
def test_horizons_are_finite_and_bounded(args):
    for f in (FADE_TTG, FADE_GOAL):
        got = float(f(*args))
        assert math.isfinite(got) and 0.0 <= got <= args[-1]


# ---------------------------------------------------------------- the policy and the closed loop
def test_turn_fade_out_of_range():
    for bad in (-0.1, 10.5, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"turn_fade must be a finite number >= 0 and <= 10"):
            ControllerConfig(turn_fade=bad)


@pytest.mark.parametrize("horizon", ["time-to-go", "continuous"])
def test_policy_without_turn_is_the_straight_goal_for_any_fade(horizon):
    """omega_t = 0: the fading turn's goal and command are eq. (8)'s, bit for bit."""
    from interception.control.controller import InterceptionController

    rng = np.random.default_rng(8)
    for _ in range(30):
        xi = [*rng.uniform(-8, 8, 2), *rng.uniform(-1.5, 1.5, 2)]
        a = InterceptionController(ControllerConfig(horizon_mode=horizon))(*xi)
        b = InterceptionController(ControllerConfig(horizon_mode=horizon, turn_fade=0.7))(*xi, omega_t=0.0)
        assert a == b


def test_continuous_goal_is_continuous_in_the_turn_rate():
    """With the continuous horizon the goal of a turning person tends to eq. (8)'s as omega_t -> 0
    (the straight goal's blended stand-off point and the least-lag time), with and without a fade."""
    from interception.control.controller import InterceptionController

    rng = np.random.default_rng(9)
    for fade in (0.0, 0.6):
        ctrl = InterceptionController(ControllerConfig(horizon_mode="continuous", turn_fade=fade))
        for _ in range(40):
            xi = [*rng.uniform(2, 8, 1), *rng.uniform(-6, 6, 1), *rng.uniform(-1.6, 1.6, 2)]
            a, b = ctrl(*xi), ctrl(*xi, omega_t=1e-7)
            goal = [c.e * np.array([np.cos(c.alpha), np.sin(c.alpha)]) for c in (a, b)]
            assert np.hypot(*(goal[0] - goal[1])) < 1e-4
            assert abs(a.horizon - b.horizon) < 1e-4


def test_a_fading_turn_still_catches_the_circle_walker():
    """Table I's circle walker with exact sensing and its true turn rate: a slowly fading
    turn (lambda = 0.05 1/s) with the continuous horizon arrives from the specified angle to
    within 2 degrees, with no leap of the goal, and never closer than d_stop while moving."""
    from interception.simulation import metrics
    from interception.simulation import simulation
    from interception.simulation import scenarios
    from test_turning import _KnownTurn

    s = scenarios.get("circle")
    rate = s.walker.turn * s.walker.speed / s.walker.radius
    config = s.controller.replace(horizon_mode="continuous", turn_fade=0.05)
    ep = simulation.simulate(s, config, sensing=_KnownTurn(rate))
    m = ep.metrics
    assert m["arrived"] and abs(m["approach_angle_error_deg"]) < 2.0
    assert metrics.max_goal_step(ep) < 0.5
    assert m["min_distance_robot_moving_m"] > config.d_stop


# ---------------------------------------------------------------- against independent computations
def test_the_spiral_is_the_integrated_walk():
    """The person, their stand-off point and their velocities after tau against scipy's
    integration (DOP853, tolerances 1e-12) of the walk itself: heading' = omega_t exp(-lambda t),
    position' = the velocity turned by the heading, with no closed form for the heading used."""
    from scipy.integrate import solve_ivp

    rng = np.random.default_rng(31)
    for _ in range(25):
        xi, v = rng.uniform(-5, 5, 2), rng.uniform(-1.5, 1.5, 2)
        s = xi + rng.uniform(-1.5, 1.5, 2)
        w, lam, h = rng.uniform(-1.2, 1.2), rng.uniform(0, 2), rng.uniform(0.05, 4)

        def walk(t, y):
            c, d = math.cos(y[2]), math.sin(y[2])
            return [c * v[0] - d * v[1], d * v[0] + c * v[1], w * math.exp(-lam * t)]

        end = solve_ivp(walk, (0, h), [*xi, 0.0], method="DOP853", rtol=1e-12, atol=1e-12).y[:, -1]
        R = np.array([[math.cos(end[2]), -math.sin(end[2])], [math.sin(end[2]), math.cos(end[2])]])
        got = _fade(*xi, *v, w, lam, *s, h)
        np.testing.assert_allclose(_fade(*xi, *v, w, lam, *xi, h)[:2], end[:2], atol=1e-6)  # the 8-point rule
        np.testing.assert_allclose(got[:2], end[:2] + R @ (s - xi), atol=1e-6)
        np.testing.assert_allclose(got[4:], R @ v, atol=1e-10)
        J = np.array([[0.0, -1.0], [1.0, 0.0]])
        np.testing.assert_allclose(got[2:4], R @ v + w * math.exp(-lam * h) * J @ R @ (s - xi), atol=1e-10)


def _gap(xi, u, w, lam, s, vm, t):
    p = _fade(*xi, *u, w, lam, *s, t)
    return math.hypot(p[0], p[1]) - vm * t


def test_fade_time_to_go_is_the_bisected_first_root():
    """Where the first meeting is a simple root (the gap falls through 0 at 0.05 m/s or
    faster), the Newton search's tau against bisection (60 halvings) of the gap's first
    sign change, found on a 0.01 s scan: within 1e-8 s."""
    rng = np.random.default_rng(32)
    grid = np.linspace(0.0, 10.0, 1001)
    mapped = G.fade_predict.map(grid.size)
    checked = 0
    for _ in range(2000):
        if checked == 40:
            break
        xi, u, vm = _scene(rng)
        s = xi + rng.uniform(-1, 1, 2)
        w, lam = rng.uniform(-1.5, 1.5), rng.uniform(0, 2)
        out = np.array(mapped(*(np.full(grid.size, q) for q in (*xi, *u, w, lam, *s)), grid))
        gap = (np.hypot(out[0], out[1]) - vm * grid).ravel()
        if not (gap[1:] <= 0).any() or gap[0] <= 0:
            continue
        k = int(np.argmax(gap <= 0))
        lo, hi = grid[k - 1], grid[k]
        slope = (gap[k] - gap[k - 1]) / (hi - lo)
        dips = [gap[i] for i in range(1, k - 1) if gap[i - 1] > gap[i] <= gap[i + 1]]
        if slope > -0.05 or min(dips, default=1.0) < 0.05:  # near a double root: no simple first crossing
            continue
        for _ in range(60):
            mid = (lo + hi) / 2
            lo, hi = (mid, hi) if _gap(xi, u, w, lam, s, vm, mid) > 0 else (lo, mid)
        assert float(FADE_TTG(*xi, *u, w, lam, *s, vm, 10.0)) == pytest.approx((lo + hi) / 2, abs=1e-8)
        checked += 1
    assert checked == 40


# ---------------------------------------------------------------- the fade as a variant of the policy
def test_the_default_policy_builds_no_spiral(monkeypatch):
    """Without the fade the policy's graph is the one built with no fading code at all (every
    fading function replaced by one that fails when called), the same instructions; it does
    not depend on the input turn_fade. Only prediction="fade" builds the spiral."""
    from interception.control import policy as P

    def absent(*args, **kwargs):
        raise AssertionError("the default policy built the spiral")

    for horizon in P.HORIZONS:
        want = P.policy(horizon=horizon)
        with monkeypatch.context() as m:
            for name in ("fade_time_to_go", "fade_goal_horizon"):
                m.setattr(tn, name, absent)
            m.setattr(G, "fade_predict", absent)
            got = P.policy.__wrapped__(horizon=horizon)
        assert got.n_instructions() == want.n_instructions()
        assert want.sparsity_jac(want.name_in().index("turn_fade"), 0).nnz() == 0
        fading = P.policy(prediction="fade", horizon=horizon)
        assert fading.sparsity_jac(fading.name_in().index("turn_fade"), 0).nnz() > 0
        assert fading.name_in() == want.name_in()


def test_turn_fade_selects_the_variant():
    from interception.control.controller import InterceptionController

    assert ControllerConfig().policy_prediction == "target"
    assert ControllerConfig(turn_fade=0.5).policy_prediction == "fade"
    assert ControllerConfig(prediction="paper").policy_prediction == "paper"
    assert InterceptionController(ControllerConfig(turn_fade=0.5))._function.name().startswith("policy_consistent_fade")
    assert "fade" not in InterceptionController(ControllerConfig())._function.name()


def test_turn_fade_with_the_papers_prediction_is_refused():
    with pytest.raises(ValueError, match=r"turn_fade must be 0 with prediction 'paper'"):
        ControllerConfig(prediction="paper", turn_fade=0.5)
    with pytest.raises(ValueError, match=r"prediction must be one of target, paper, got 'fade'"):
        ControllerConfig(prediction="fade")


@pytest.mark.parametrize("horizon", ["time-to-go", "continuous"])
def test_the_fading_goal_is_the_spiral_at_its_horizon(horizon):
    """The variant's goal of a turning person: the stand-off point along the spiral
    (``fade_predict``) at the horizon of ``fade_time_to_go`` / ``fade_goal_horizon``,
    composed here from the generated functions by hand."""
    from interception.control.controller import InterceptionController

    config = ControllerConfig(horizon_mode=horizon, turn_fade=0.7)
    ctrl = InterceptionController(config)
    horizon_of = FADE_GOAL if horizon == "continuous" else FADE_TTG
    rng = np.random.default_rng(33)
    for _ in range(30):
        xi = [*rng.uniform(3, 8, 1), *rng.uniform(-4, 4, 1), *rng.uniform(-1.2, 1.2, 2)]
        w = rng.uniform(-1, 1)
        c = ctrl(*xi, omega_t=w)
        # the straight goal's stand-off point (with the continuous horizon: blended, and led round the person)
        d = config.d_stop + config.stop_margin
        _, bearing, _, sigma_walk, vt = (float(q) for q in G.error_coordinates(*xi, config.beta))
        if horizon == "continuous":
            weight = float(G.walking_weight(xi[2], xi[3], config.v_walk_min))
            s = [float(q) for q in G.detour_standoff_point(xi[0], xi[1], sigma_walk, bearing, weight, d,
                                                                     config.view_limit)[:2]]
        else:
            sigma = bearing if vt < config.v_walk_min else sigma_walk
            s = [float(q) for q in G.standoff_point(xi[0], xi[1], sigma, d)]
        tau = float(horizon_of(*xi, w, 0.7, *s, config.v_plan, config.tau_max))
        goal = _fade(*xi, w, 0.7, *s, tau)[:2]
        assert c.horizon == pytest.approx(tau, abs=1e-12)
        np.testing.assert_allclose(c.e * np.array([math.cos(c.alpha), math.sin(c.alpha)]), goal, atol=1e-9)


FADE_EPISODES = [("straight", "time-to-go", 0), ("sine-high", "time-to-go", 1), ("circle", "continuous", 2),
                 ("sine-low", "continuous", 3)]


@pytest.mark.parametrize("walker, horizon, seed", FADE_EPISODES)
def test_the_batch_engine_runs_the_fade_as_the_readable_path(walker, horizon, seed):
    """Whole episodes with the IMM and a fading turn (camera, seeded): every row and metric
    of the batch engine (casadi's virtual machine) equal to simulation.simulate's to 1e-9."""
    from test_batch import assert_same_episode, assert_same_metrics, reference

    from interception.batch import batch

    s = scenarios_get(walker)
    s = s.replace(seed=seed, estimation=s.estimation.replace(model="imm"))
    config = s.controller.replace(horizon_mode=horizon, turn_fade=0.5)
    task = (s, config, False)
    assert batch.variant(batch._task(task))[1] == "fade"
    got, = batch.run_batch([task], "vm", rows=True)
    want, failure = reference(s, config)
    assert_same_episode(got, want)
    result, = batch.run([task], "vm")
    assert_same_metrics(result, want.metrics, failure, want.sensing["tracked_fraction"])


def test_the_batch_engine_runs_the_fade_on_a_recorded_person():
    from test_batch import assert_same_episode, reference

    from interception.batch import batch
    from interception.people import pedestrians
    from interception.simulation import scenarios

    name = "eth_hotel"
    person = pedestrians.people(name, 12.0)[0]
    s = scenarios.recorded(name, person, seed=person, min_duration=12.0)
    s = s.replace(estimation=s.estimation.replace(model="imm"))
    config = s.controller.replace(turn_fade=0.5)
    got, = batch.run_batch([(s, config, False)], "vm", rows=True)
    want, _ = reference(s, config)
    assert_same_episode(got, want)


def scenarios_get(name):
    from interception.simulation import scenarios

    return scenarios.get(name)


def test_turn_fade_on_the_command_line(tmp_path, capsys, monkeypatch):
    """--turn-fade RATE reaches the controller of simulate, table, pedestrians and sweep, and a
    rate outside [0, MAX_TURN_FADE] exits 2 naming the option and its range."""
    import json

    from interception.cli import main
    from interception.comparison import experiments

    circle = ["simulate", "--target", "circle", "--seed", "0", "--prediction-model", "imm", "--json"]
    assert main([*circle, "--turn-fade", "0.5"]) == 0
    faded = json.loads(capsys.readouterr().out)
    assert main([*circle, "--turn-fade", "0"]) == 0
    kept = json.loads(capsys.readouterr().out)
    assert faded["controller"]["turn_fade"] == 0.5 and kept["controller"]["turn_fade"] == 0.0
    assert faded["arrival_time_s"] != kept["arrival_time_s"]  # the fading turn's goal is another
    assert main(["sweep", "--target", "circle", "--seeds", "1", "--prediction-model", "imm", "--turn-fade", "0.5",
                 "--engine", "vm", "--processes", "1", "--output", str(tmp_path / "r.csv"), "--json"]) == 0
    swept = json.loads(capsys.readouterr().out)
    assert swept["overall"]["arrival_time_s"]["median"] == pytest.approx(faded["arrival_time_s"], abs=1e-9)
    seen = {}

    def capture(name):
        def run(*args, **kwargs):
            seen[name] = kwargs["turn_fade"]
            raise ValueError("captured")
        return run
    monkeypatch.setattr(experiments, "table_i", capture("table"))
    monkeypatch.setattr(experiments, "pedestrian_sweep", capture("pedestrians"))
    assert main(["table", "--turn-fade", "0.25"]) == 2
    assert main(["pedestrians", "eth_hotel", "--turn-fade", "2"]) == 2
    assert seen == {"table": 0.25, "pedestrians": 2.0}
    capsys.readouterr()
    for command in (["simulate"], ["table"], ["pedestrians", "eth_hotel"], ["sweep"]):
        for bad in ("-0.5", "10.5", "inf", "x"):
            with pytest.raises(SystemExit) as exit_:
                main([*command, "--turn-fade", bad])
            assert exit_.value.code == 2
            assert f"argument --turn-fade: must be a finite number >= 0 and <= {MAX_TURN_FADE:g}, got '{bad}'" in \
                capsys.readouterr().err
