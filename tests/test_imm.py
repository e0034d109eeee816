"""The IMM of the straight and the turning walker: model probabilities, the
turn rate, gating and track loss, consistency on its own model and on people
who turn, and bad input."""

import math

import numpy as np
import pytest
from scipy.stats import chi2

from interception.estimation import consistency as cs
from interception import generated as G
from interception.estimation.ekf import FilterConfig
from interception.estimation.imm import IMMConfig, TurningIMM
from interception.people.walkers import CircleWalker, StraightWalker

CARTESIAN = FilterConfig(measurement="cartesian", sigma_position=0.05)


def track(walker, config, seconds=12.0, T=0.2, seed=0, sigma=0.05):
    """A standing observer at the origin following the walker with Cartesian detections."""
    rng = np.random.default_rng(seed)
    f = TurningIMM(config)
    for k in range(int(round(seconds / T)) + 1):
        if k:
            f.predict(0.0, 0.0, T)
        p, _ = walker.state(k * T)
        f.update(p + rng.normal(0.0, sigma, 2))
    return f


def test_transition_matrix_follows_the_step():
    c = IMMConfig(sojourn_cv=5.0, sojourn_ct=2.0)
    for T in (1 / 15, 0.4, 2.0):
        M = c.transition(T)
        np.testing.assert_allclose(M.sum(axis=1), 1.0, rtol=0, atol=1e-15)
        assert M[0, 0] == pytest.approx(math.exp(-T / 5.0)) and M[1, 1] == pytest.approx(math.exp(-T / 2.0))
    # the mean stay in a mode is the sojourn time: sum_k k T p^(k-1) (1 - p) = T / (1 - p) -> sojourn as T -> 0
    assert 1e-3 / (1 - c.transition(1e-3)[0, 0]) == pytest.approx(5.0, rel=1e-3)


def stationary(config):
    """The share of time in each model of the model chain, [cv, ct]."""
    return np.array([config.sojourn_cv, config.sojourn_ct]) / (config.sojourn_cv + config.sojourn_ct)


def test_straight_walker_is_straight():
    """Walking straight, the turning model (at omega_t ~ 0) explains the detections as well
    as the straight one: the probabilities stay at the chain's own, the turn rate at 0."""
    config = IMMConfig(filter=CARTESIAN)
    f = track(StraightWalker(start=(3.0, -2.0), heading=0.7, speed=1.3), config)
    assert f.mu[0] > stationary(config)[0] - 0.02
    assert abs(f.filters[1].x[4, 0]) < 0.03
    np.testing.assert_allclose(f.x[:2], 1.3 * np.array([math.cos(0.7), math.sin(0.7)]), atol=0.1)


@pytest.mark.parametrize("turn", [1, -1])
def test_circle_walker_turns(turn):
    walker = CircleWalker(start=(3.0, 1.0), heading=0.3, speed=1.2, radius=3.0, turn=turn)
    config = IMMConfig(filter=CARTESIAN)
    f = track(walker, config)
    assert f.mu[1] > stationary(config)[1] + 0.25
    assert f.filters[1].x[4, 0] == pytest.approx(turn * 1.2 / 3.0, rel=0.1)
    # the mixed prediction along the arc beats the straight one after 2 s
    p, _ = walker.state(12.0 + 2.0)
    x1, x2, vx, vy = f.estimate()
    straight = np.array([float(o) for o in G.predict_goal(x1, x2, vx, vy, 2.0)])
    assert np.hypot(*(f.predict_position(2.0) - p)) < 0.5 * np.hypot(*(straight - p))


def test_a_miss_keeps_the_predicted_mode_probabilities():
    f = track(CircleWalker(start=(3.0, 1.0), speed=1.2, radius=3.0), IMMConfig(filter=CARTESIAN), seconds=3.0)
    mu = f.mu
    f.predict(0.0, 0.0, 0.4)
    np.testing.assert_allclose(f.mu, mu @ f.config.transition(0.4), rtol=1e-12)
    assert f.update(None).status == "missed"
    f.predict(0.0, 0.0, 0.4)
    np.testing.assert_allclose(f.mu, mu @ f.config.transition(0.4) @ f.config.transition(0.4), rtol=1e-12)


@pytest.mark.parametrize("models", [("cv", "ct"), ("ct",)])
def test_gate_rejects_outliers_and_loses_the_track(models):
    config = IMMConfig(filter=CARTESIAN.replace(max_rejections=3), models=models)
    f = track(StraightWalker(start=(3.0, 0.0), speed=1.0), config, seconds=4.0)
    x, P = f.x, f.P
    result = f.update(f.x[2:4] + [5.0, 0.0])
    assert result.status == "rejected" and result.nis > chi2.ppf(0.99, 2)
    np.testing.assert_array_equal(f.x, x)
    np.testing.assert_array_equal(f.P, P)
    f.update(f.x[2:4] + [5.0, 0.0])
    f.update(f.x[2:4] + [5.0, 0.0])
    assert f.lost
    assert f.update(f.x[2:4] + [5.0, 0.0]).status == "reinitialised"


def test_track_lost_after_reinit_after_without_detections():
    f = track(StraightWalker(start=(3.0, 0.0), speed=1.0), IMMConfig(filter=CARTESIAN), seconds=2.0)
    for _ in range(8):
        f.predict(0.0, 0.0, 0.4)  # 3.2 s > reinit_after = 3 s
    assert f.lost


def test_turning_ekf_is_consistent_on_its_own_model():
    """Truth drawn from the coordinated turn with the filter's own noise (white world
    acceleration q, turn-rate random walk q_turn), seen by a driving robot: the run-averaged
    NEES (5 dof) stays inside the 95 % band at most steps and on average."""
    runs, steps, T = 40, 150, 1 / 15
    q, q_turn, sigma = 0.05, 0.02, 0.1
    config = IMMConfig(filter=FilterConfig(measurement="cartesian", sigma_position=sigma), models=("ct",),
                       q_ct=q, q_turn=q_turn, sigma_turn0=0.5)
    rng = np.random.default_rng(1)
    C = q * np.array([[T ** 3 / 3, T ** 2 / 2], [T ** 2 / 2, T]])
    L = np.linalg.cholesky(C)
    nees = np.zeros((runs, steps))
    for r in range(runs):
        f = TurningIMM(config)
        s = np.array([*rng.normal(0, 1.0, 2), 5.0, 1.0, rng.normal(0, 0.5)])  # [v^R, xi, omega_t] drawn from the prior
        pose_cmd = (0.5, 0.3)
        for k in range(steps):
            if k:
                f.predict(*pose_cmd, T)
                s = np.array([float(o) for o in G.turn_step(*s, *pose_cmd, T)])
                # the noise: isotropic, so its F_R form is that of F_W
                n = rng.standard_normal((2, 2)) @ L.T  # [axis, (position, velocity)]
                s[2:4] += n[:, 0]
                s[0:2] += n[:, 1]
                s[4] += rng.normal(0.0, math.sqrt(q_turn * T))
            f.update(s[2:4] + rng.normal(0.0, sigma, 2))
            e = f.x - s
            nees[r, k] = e @ np.linalg.solve(f.P, e)
    avg = nees[:, 10:].mean(axis=0)
    low, high = chi2.ppf([0.025, 0.975], 5 * runs) / runs
    assert low < avg.mean() < high
    assert np.mean((avg > low) & (avg < high)) > 0.85


@pytest.mark.parametrize("name", ["circle", "u-turn"])
def test_imm_is_not_overconfident_on_people_who_turn(name):
    """On the camera's detections of the circle and u-turn walkers (10 runs), the IMM's
    average NEES and NIS do not exceed the upper 95 % chi-square bound. (On the sine
    walker, whose turn rate changes all the time, they do: see the book.)"""
    result = cs.monte_carlo([cs.walkers()[name]] * 10, "imm", duration=12.0)
    assert result["NEES"] <= result["NEES_band"][1]
    assert result["NIS"] <= result["NIS_band"][1]


@pytest.mark.parametrize("change, message", [
    ({"q_ct": -1.0}, "q_ct"), ({"sojourn_cv": 0.0}, "sojourn_cv"), ({"mu_ct": 1.0}, "mu_ct"),
    ({"models": ("cv",)}, "models"), ({"filter": None}, "filter"), ({"sigma_turn0": float("nan")}, "sigma_turn0"),
])
def test_bad_config(change, message):
    with pytest.raises(ValueError, match=message):
        IMMConfig(**change)


def test_bad_input():
    f = TurningIMM()
    with pytest.raises(ValueError, match="z"):
        f.update([1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match="depth"):
        f.update([-1.0, 0.0])
    with pytest.raises(ValueError, match="T"):
        f.predict(0.0, 0.0, 0.0)
    with pytest.raises(ValueError, match="R must be None"):
        f.update([3.0, 0.1], R=np.eye(2))
    f.update([3.0, 0.1])
    with pytest.raises(ValueError, match="tau"):
        f.predict_position(-1.0)


# ---------------------------------------------------------------- in the closed loop's sensing
from interception.estimation.ekf import TargetEKF  # noqa: E402
from interception.estimation.imm import TrackedIMM  # noqa: E402
from interception.simulation.sensing import CameraEKF, EstimationConfig  # noqa: E402
from interception.people.walkers import UTurnWalker  # noqa: E402


def test_tracked_imm_manages_the_track_as_the_ekf():
    """Tentative, confirmed after confirm_hits, aged and lost exactly as TargetEKF on the same detections."""
    rng = np.random.default_rng(2)
    walker = StraightWalker(start=(4.0, -1.0), heading=1.0, speed=1.1)
    ekf, imm = TargetEKF(CARTESIAN), TrackedIMM(IMMConfig(filter=CARTESIAN))
    T = 1 / 15
    for k in range(40):
        if k:
            ekf.predict(0.2, 0.1, T), imm.predict(0.2, 0.1, T)
        z = walker.state(k * T)[0] + rng.normal(0.0, 0.05, 2) if k % 7 != 3 else None
        assert ekf.update(z).status == imm.update(z).status
        assert (ekf.confirmed, ekf.has_track, ekf.track_age) == (imm.confirmed, imm.has_track, imm.track_age)
    for _ in range(50):  # no detections: the track ages, then is lost
        ekf.predict(0.2, 0.1, T), imm.predict(0.2, 0.1, T)
        assert (ekf.confirmed, ekf.lost, ekf.track()["track_age"]) == (imm.confirmed, imm.lost, imm.track()["track_age"])
    assert imm.lost and imm.track()["omega_t"] == 0.0


def test_tracked_imm_snapshot_replays_exactly():
    """restore(snapshot) and the same steps again give the same estimate, bit for bit (late detections)."""
    rng = np.random.default_rng(4)
    walker = CircleWalker(start=(3.0, 1.0), speed=1.2, radius=3.0)
    f = TrackedIMM(IMMConfig(filter=CARTESIAN))
    zs = [walker.state(k * 0.1)[0] + rng.normal(0.0, 0.05, 2) for k in range(60)]
    for k, z in enumerate(zs[:40]):
        if k:
            f.predict(0.0, 0.0, 0.1)
        f.update(z)
    saved = f.snapshot()

    def forward():
        for z in zs[40:]:
            f.predict(0.3, -0.2, 0.1)
            f.update(z)
        return f.x, f.P, f.omega_t, f.imm.mu, f.track()

    first = forward()
    f.restore(saved)
    again = forward()
    for a, b in zip(first[:4], again[:4]):
        np.testing.assert_array_equal(a, b)
    assert first[4] == again[4]


def _u_turn_losses(config, seeds, radius=1.0, speed=1.2):
    """Track losses of the sensing's IMM over a U-turn at speed / radius rad/s, seen through the
    camera's range-bearing noise at 15 Hz by a robot driving at 0.4 m/s."""
    from interception.estimation.consistency import _detect, start

    losses = 0
    for seed in seeds:
        walker = UTurnWalker(start=(0.0, 0.0), heading=0.0, speed=speed, turn_after=4.0, radius=radius)
        rng = np.random.default_rng(seed)
        f, pose, dt = TrackedIMM(config), start(walker), 1 / 15
        for k in range(151):
            if k:
                f.predict(0.4, 0.0, dt)
                pose = np.array([float(o) for o in G.unicycle_step(*pose, 0.4, 0.0, dt)])
            p, u = walker.state(k * dt)
            status = f.update(_detect(rng, [float(o) for o in G.relative_state(*pose, *p, *u)],
                                      FilterConfig().noise)).status
            losses += status == "reinitialised"
    return losses


def test_sharp_turn_keeps_the_track_more_often():
    """A U-turn of 1 m radius at 1.2 m/s (1.2 rad/s, eight prior deviations), 20 runs: gated on the
    combined prediction, the IMM lost the track 12 times (the combined prediction lags the turning
    model's, and the gate threw away the detections that would have taught it the turn); gated on the
    model that explains each detection best, 3 times. A turn-rate noise q_turn of 0.1 loses it never,
    but costs the closed loop on the sine walker and the prediction of recorded people (see the book)."""
    assert _u_turn_losses(IMMConfig(), range(20)) <= 3
    assert _u_turn_losses(IMMConfig(q_turn=0.1), range(20)) == 0


def test_camera_sensing_with_the_imm_gives_the_turn_rate():
    walker = CircleWalker(start=(5.0, 2.0), heading=2.0, speed=1.2, radius=4.0)
    sensing = CameraEKF(EstimationConfig(model="imm"), seed=1)
    T = 0.02
    for k in range(400):
        p, u = walker.state(k * T)
        sensing.estimate(k * T, (0.0, 0.0, 0.0), tuple(p), tuple(u), (0.0, 0.0), T)
    track = sensing.track()
    assert set(track) == {"track_age", "track_confirmed", "sigma_pos", "sigma_r", "sigma_c", "reacquire_bearing",
                          "omega_t"}
    imm = sensing.ekf.imm
    w = imm.filters[1].x[4, 0]
    assert w == pytest.approx(1.2 / 4.0, rel=0.25)  # the turning model's rate
    assert imm.mu[1] > stationary(imm.config)[1]  # and the turning model the likelier one
    assert track["omega_t"] == imm.mu[1] * w  # the policy's: weighted by its probability
    assert "omega_t" not in CameraEKF(EstimationConfig(), seed=1).track()  # the straight EKF: eq. (8) as before


def test_bad_sensing_model():
    with pytest.raises(ValueError, match="model must be one of cv, ct, imm"):
        EstimationConfig(model="kalman")

