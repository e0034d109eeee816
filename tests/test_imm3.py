"""The IMM of three models (the straight walker, the turning walker and the steady
turn): its transition matrix, the turn rate it gives the policy on a walker who
keeps turning, where the IMM of two models gives a fraction of it, and bad input."""

import math

import numpy as np
import pytest

from interception import generated as G
from interception.estimation import consistency as cs
from interception.estimation.ekf import FilterConfig
from interception.estimation.imm import MODEL_SETS, IMMConfig, TrackedIMM
from interception.people.walkers import CircleWalker

THREE = MODEL_SETS["imm3"]


def test_transition_matrix_of_three_models_follows_the_step():
    c = IMMConfig(models=THREE, sojourn_cv=5.0, sojourn_ct=2.0, sojourn_st=40.0)
    for T in (1 / 15, 0.4, 2.0):
        M = c.transition(T)
        np.testing.assert_allclose(M.sum(axis=1), 1.0, rtol=0, atol=1e-15)
        np.testing.assert_allclose(np.diag(M), np.exp(-T / np.array([5.0, 2.0, 40.0])), rtol=1e-15)
        # the leaving probability shared equally by the two other models
        for i in range(3):
            others = [M[i, j] for j in range(3) if j != i]
            assert others[0] == others[1] == pytest.approx((1 - M[i, i]) / 2, rel=1e-15)
    # two models: the matrix as it was, [[p_cv, 1 - p_cv], [1 - p_ct, p_ct]]
    two = IMMConfig(sojourn_cv=5.0, sojourn_ct=2.0).transition(0.4)
    p_cv, p_ct = math.exp(-0.4 / 5.0), math.exp(-0.4 / 2.0)
    assert two.tolist() == [[p_cv, 1 - p_cv], [1 - p_ct, p_ct]]


def _turn_rate_on_a_circle(models, seed, seconds=10.0, radius=10.0, speed=1.2):
    """A standing observer's IMM after ``seconds`` of a walker on Table I's circle (10 m at
    1.2 m/s), seen through the camera's range-bearing noise at 15 Hz: (the policy's turn
    rate over the truth, the model probabilities)."""
    walker = CircleWalker(start=(5.0, 2.0), heading=2.0, speed=speed, radius=radius)
    rng, f, T = np.random.default_rng(seed), TrackedIMM(IMMConfig(models=models)), 1 / 15
    pose = np.zeros(3)
    for k in range(int(round(seconds / T)) + 1):
        if k:
            f.predict(0.0, 0.0, T)
        p, u = walker.state(k * T)
        f.update(cs._detect(rng, [float(o) for o in G.relative_state(*pose, *p, *u)], FilterConfig().noise))
    return f.omega_t / (walker.turn * speed / radius), f.imm.mu


def test_the_steady_turn_gives_the_policy_the_circle_walkers_turn_rate():
    """On a steady turn the straight model's white acceleration follows the turn about as well as
    the turning model, so the IMM of two models stays unsure and the policy's turn rate is about a
    third of the truth (mean of 8 seeds); the steady turn explains the detections better than
    either, its probability rises above one half on every seed and the policy's rate comes within
    20 % of the truth."""
    seeds = range(8)
    three = [_turn_rate_on_a_circle(THREE, seed) for seed in seeds]
    assert min(mu[2] for _, mu in three) > 0.5
    assert np.mean([ratio for ratio, _ in three]) == pytest.approx(1.0, abs=0.2)
    two = [_turn_rate_on_a_circle(MODEL_SETS["imm"], seed)[0] for seed in seeds]
    assert np.mean(two) < 0.5


@pytest.mark.parametrize("change, message", [
    ({"q_st": -1.0}, "q_st"), ({"q_turn_st": float("nan")}, "q_turn_st"), ({"sojourn_st": 0.0}, "sojourn_st"),
    ({"mu_st": 0.0}, "mu_st"), ({"mu_ct": 0.5, "mu_st": 0.5}, "mu_ct \\+ mu_st"),
    ({"models": ("cv", "st")}, "models"),
])
def test_bad_config_of_three_models(change, message):
    with pytest.raises(ValueError, match=message):
        IMMConfig(**{"models": THREE, **change})


def test_the_steady_turn_keeps_a_sharp_u_turn_tracked():
    """The U-turn of ``test_imm.test_sharp_turn_keeps_the_track_more_often`` (1.2 rad/s, 20 runs):
    the steady turn's long sojourn keeps its small covariance out of the turning model's mixing,
    and the track is lost at most 4 times (the two models: 3); with a sojourn of 5 s, 8 times."""
    from test_imm import _u_turn_losses

    assert _u_turn_losses(IMMConfig(models=THREE), range(20)) <= 4
    assert _u_turn_losses(IMMConfig(models=THREE, sojourn_st=5.0), range(20)) >= 8
