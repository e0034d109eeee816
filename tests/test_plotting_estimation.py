"""The estimation plots draw what they are given, and the Monte-Carlo NEES helper
reproduces the difference between the two models."""

import numpy as np

from interception.simulation import simulation
from interception.simulation import scenarios
from interception.plotting_estimation import monte_carlo_nees, plot_estimate, plot_nees
from interception.simulation.sensing import CameraEKF


def test_plot_estimate_draws_band_and_truth(tmp_path):
    sensing = CameraEKF(seed=1)
    simulation.simulate(scenarios.get("straight"), sensing=sensing, duration=4.0)
    path = tmp_path / "estimate.png"
    fig = plot_estimate(sensing.history, path=path)
    assert len(fig.axes) == 4 and path.read_bytes()[:4] == b"\x89PNG"
    h = sensing.history
    line = fig.axes[0].lines[1]  # the estimate of xi1
    assert np.array_equal(line.get_ydata(), h["estimate"][:, 2])


def test_monte_carlo_nees_separates_the_models(tmp_path):
    results = {m: monte_carlo_nees(m, runs=8, seconds=8.0, seed=2) for m in ("derived", "paper")}
    t, nees = results["derived"]
    assert nees.shape == (8, 120) and t[1] - t[0] == 1 / 15
    assert results["paper"][1][:, 30:].mean() > 3 * nees[:, 30:].mean()
    fig = plot_nees(results, path=tmp_path / "nees.png")
    assert len(fig.axes[0].lines) >= 2
