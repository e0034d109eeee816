"""Plots of the filter at work, for the book and for reports.

* :func:`plot_estimate`: the estimate and its 3-sigma band against the truth,
  from a :class:`~interception.simulation.sensing.CameraEKF` history;
* :func:`monte_carlo_nees` and :func:`plot_nees`: the average NEES of the
  derived and the paper's model over seeded Monte-Carlo runs while the robot
  turns, against the chi-square band.
"""

import matplotlib

matplotlib.use("Agg") if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline") else None
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import numpy as np  # noqa: E402
from scipy.stats import chi2  # noqa: E402

from interception import generated as G  # noqa: E402
from interception.estimation.ekf import FilterConfig, TargetEKF  # noqa: E402
from interception.evaluate import evaluate  # noqa: E402

_PANELS = ((2, r"$\xi_1$ [m]"), (3, r"$\xi_2$ [m]"), (0, r"$v_{tx}^R$ [m/s]"), (1, r"$v_{ty}^R$ [m/s]"))


def plot_estimate(history, path=None, title=None):
    """Estimate (line), 3-sigma band (shaded) and truth (dashed) of each state,
    from ``CameraEKF.history``; detections the gate rejected are marked.
    Saved to ``path`` if given. Returns the Figure."""
    t, x, var, truth = history["t"], history["estimate"], history["variance"], history["truth"]
    rejected = history["event"] == "rejected"
    fig, axes = plt.subplots(2, 2, figsize=(12, 6.5), sharex=True, constrained_layout=True)
    for ax, (i, label) in zip(axes.flat, _PANELS):
        sigma3 = 3 * np.sqrt(var[:, i])
        ax.fill_between(t, x[:, i] - sigma3, x[:, i] + sigma3, color="C0", alpha=0.2, lw=0, label=r"$\pm 3\sigma$")
        ax.plot(t, truth[:, i], color="0.3", ls="--", lw=1.2, label="truth")
        ax.plot(t, x[:, i], color="C0", lw=1.4, label="estimate")
        if rejected.any():
            ax.plot(t[rejected], x[rejected, i], "x", color="C3", ms=5, label="rejected detection")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("t [s]")
    axes[0, 0].legend(loc="best", fontsize=8)
    if title:
        fig.suptitle(title)
    if path:
        fig.savefig(path, dpi=110)
    return fig


def monte_carlo_nees(process, runs=50, seconds=20.0, rate=15.0, sigma=0.1, q=0.05, v=0.5, omega=0.8,
                     constant_velocity=False, seed=0):
    """NEES of the filter with ``process`` ("derived" or "paper") over seeded runs.

    The robot drives at ``v`` and turns at ``omega`` (exact unicycle steps); the
    person starts 5 m ahead with a velocity drawn from the filter's initial
    prior and accelerates as white noise of intensity ``q`` (exactly sampled,
    with the generated process noise), or keeps that velocity
    (``constant_velocity``). Cartesian detections at ``rate`` with noise
    ``sigma`` per axis; one filter step per detection.

    Returns (t, nees) with nees of shape (runs, steps).
    """
    T = 1.0 / rate
    steps = int(round(seconds * rate))
    rng = np.random.default_rng(seed)
    config = FilterConfig(process=process, measurement="cartesian", q=q, sigma_position=sigma)
    Q = np.array([float(o) for o in G.process_noise(T, 0.0 if constant_velocity else q)]).reshape(4, 4)
    per_axis = Q[np.ix_([0, 2], [0, 2])]  # (velocity, position) of one world axis
    L = np.linalg.cholesky(per_axis) if not constant_velocity else np.zeros((2, 2))
    pose = np.zeros(3)
    p = np.tile([5.0, 1.0], (runs, 1))
    u = rng.normal(0.0, config.sigma_velocity0, (runs, 2))
    filters = [TargetEKF(config) for _ in range(runs)]
    nees = np.empty((runs, steps))
    for k in range(steps):
        if k > 0:
            pose = np.array([float(o) for o in G.unicycle_step(*pose, v, omega, T)])
            w = rng.standard_normal((runs, 2, 2)) @ L.T  # [run, axis, (velocity, position)]
            # Constant velocity over T: the derived step with the frame at rest (v = omega = 0).
            ux, uy, px, py = evaluate("relative_step", u[:, 0], u[:, 1], p[:, 0], p[:, 1], 0.0, 0.0, T)
            p = np.column_stack([px, py]) + w[:, :, 1]
            u = np.column_stack([ux, uy]) + w[:, :, 0]
        xi1, xi2, vtx, vty = evaluate("relative_state", *pose, p[:, 0], p[:, 1], u[:, 0], u[:, 1])
        truth = np.column_stack([vtx, vty, xi1, xi2])
        z = truth[:, 2:] + sigma * rng.standard_normal((runs, 2))
        for r, ekf in enumerate(filters):
            if k > 0:
                ekf.predict(v, omega, T)
            ekf.update(z[r])
            e = ekf.x - truth[r]
            nees[r, k] = e @ np.linalg.solve(ekf.P, e)
    return np.arange(steps) * T, nees


def plot_nees(results, dof=4, path=None, title=None):
    """The average NEES over the runs at each step, for each entry of
    ``results`` ({label: (t, nees)}), with the 95 % chi-square band of such an
    average. Saved to ``path`` if given. Returns the Figure."""
    fig, ax = plt.subplots(figsize=(9, 4.2), constrained_layout=True)
    runs = None
    for i, (label, (t, nees)) in enumerate(results.items()):
        runs = nees.shape[0]
        ax.plot(t, nees.mean(axis=0), color=f"C{i}", lw=1.3, label=f"{label} (mean {nees.mean():.1f})")
    low, high = chi2.ppf([0.025, 0.975], dof * runs) / runs
    ax.axhspan(low, high, color="0.5", alpha=0.25, lw=0, label=f"95 % band, {runs} runs")
    ax.axhline(dof, color="0.3", lw=0.8, ls=":")
    ax.set_yscale("log")
    ax.yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
    ax.yaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.set_yticks([1, 2, dof, 10, 20, 50, 100])
    ax.set_xlabel("t [s]")
    ax.set_ylabel(f"average NEES ({dof} states)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="best", fontsize=8)
    if title:
        ax.set_title(title)
    if path:
        fig.savefig(path, dpi=110)
    return fig
