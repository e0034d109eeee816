"""Plots of episodes: the paths, the distance, and the angles over time.

The CLI (``simulate --plot``) and the book draw with these functions.
"""

import matplotlib

matplotlib.use("Agg") if matplotlib.get_backend().lower() not in ("agg", "module://matplotlib_inline.backend_inline") else None
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def _arrow(ax, x, y, heading, color, length=0.6):
    ax.annotate("", xy=(x + length * np.cos(heading), y + length * np.sin(heading)), xytext=(x, y),
                arrowprops=dict(arrowstyle="->", color=color, lw=1.5))


def plot_paths(ax, episode, label=None, color="C0"):
    """The robot's and the person's paths in F_W, with headings at start and end."""
    pose, person = episode.pose, episode.person
    ax.plot(person[:, 0], person[:, 1], color="0.45", lw=1.2, ls="--", label="person" if label is None else None)
    ax.plot(pose[:, 0], pose[:, 1], color=color, lw=1.8, label=label or "robot")
    ax.plot(*person[0], "o", color="0.45", ms=5)
    ax.plot(*person[-1], "s", color="0.45", ms=6)
    _arrow(ax, *pose[0], color)
    _arrow(ax, *pose[-1], color)
    ax.add_patch(plt.Circle(person[-1], episode.config.d_stop, fill=False, ls=":", color="0.45"))
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def plot_episode(episode, path=None, title=None):
    """Paths, distance and angles of one episode; saved to ``path`` if given.

    Returns the matplotlib Figure.
    """
    fig, axes = plt.subplots(1, 3, figsize=(14, 4.4), constrained_layout=True)
    plot_paths(axes[0], episode)
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title("paths (dashed: person; circle: stand-off)")

    t = episode.t
    ax = axes[1]
    ax.plot(t, episode.distance, label="distance to person")
    ax.plot(t, episode.errors[:, 0], label="e (to predicted goal)")
    ax.axhline(episode.config.d_stop, color="0.5", ls=":", label="d_stop")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[m]")
    ax.legend(fontsize=8)
    ax.set_title("distances")

    ax = axes[2]
    for i, name in ((1, r"$\alpha$"), (2, r"$\theta_e$"), (3, r"$\sigma$")):
        ax.plot(t, np.rad2deg(episode.errors[:, i]), label=name)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("[deg]")
    ax.legend(fontsize=8)
    ax.set_title("error angles")
    if episode.arrival_index is not None:
        for a in axes[1:]:
            a.axvline(t[episode.arrival_index], color="k", lw=0.8, ls="--")
    m = episode.metrics
    fig.suptitle(title or _caption(m), fontsize=10)
    if path:
        fig.savefig(path, dpi=110)
    return fig


def _caption(m):
    if not m.get("arrived"):
        return f"{m['scenario']}: did not arrive within {m['duration_s']:.0f} s"
    angle = m["approach_angle_error_deg"]
    angle = "n/a" if angle is None else f"{angle:+.1f} deg"
    return (f"{m['scenario']}: arrived at {m['arrival_time_s']:.2f} s, approach-angle error {angle}, "
            f"min distance {m['min_distance_m']:.2f} m, {'intercepted' if m['intercepted'] else 'not intercepted'}")


def plot_comparison(episodes, path=None):
    """Paths of several episodes of one scenario, e.g. ``compare_labels``."""
    fig, ax = plt.subplots(figsize=(6.5, 5.5), constrained_layout=True)
    for i, (label, episode) in enumerate(episodes.items()):
        plot_paths(ax, episode, label=f"{label}: {_caption(episode.metrics).split(': ', 1)[1]}", color=f"C{i}")
    ax.legend(fontsize=7, loc="best")
    if path:
        fig.savefig(path, dpi=110)
    return fig


# ---------------------------------------------------------------- the paper's figures
def _mark_arrival(ax, episode, color):
    if episode.arrival_index is not None:
        ax.axvline(episode.t[episode.arrival_index], color=color, lw=0.8, ls=":")


def plot_angle_error(ax, episodes):
    """Approach-angle error over time (metrics.approach_angle_errors), one curve
    per episode of ``{label: Episode}``; dotted lines: the arrivals."""
    from interception.simulation import metrics

    for i, (label, episode) in enumerate(episodes.items()):
        color = ("k", "g", "C1", "C3")[i % 4]
        ax.plot(episode.t, np.rad2deg(metrics.approach_angle_errors(episode)), color=color, lw=1.4, label=label)
        _mark_arrival(ax, episode, color)
    ax.axhline(0.0, color="0.6", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("approach-angle error [deg]")
    ax.legend(fontsize=8)


def figure_angle_errors(panels):
    """Fig. 4: angle errors with and without prediction, one panel per walker:
    ``{walker: {label: Episode}}`` (black: with prediction, green: without, as in the paper)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(6 * len(panels), 4), constrained_layout=True, squeeze=False)
    for ax, (walker, episodes) in zip(axes[0], panels.items()):
        plot_angle_error(ax, episodes)
        ax.set_title(f"({'abcdefgh'[list(panels).index(walker)]}) {walker} walker")
    fig.suptitle("Fig. 4 equivalent: interception with and without prediction (camera + EKF)", fontsize=10)
    return fig


def _series_figure(episodes, series, title):
    """One panel per entry of ``series``: (ylabel, function of an episode -> values)."""
    fig, axes = plt.subplots(len(series), 1, figsize=(7, 2.8 * len(series)), constrained_layout=True,
                             squeeze=False, sharex=True)
    for ax, (ylabel, values) in zip(axes[:, 0], series):
        for i, (label, episode) in enumerate(episodes.items()):
            color = ("C0", "C3", "C2", "C1")[i % 4]
            ax.plot(episode.t, values(episode), color=color, lw=1.3, label=label)
            _mark_arrival(ax, episode, color)
        ax.set_ylabel(ylabel)
        ax.legend(fontsize=8)
    axes[-1, 0].set_xlabel("t [s]")
    fig.suptitle(title, fontsize=10)
    return fig


def figure_velocities(episodes):
    """Fig. 6: the robot's linear and angular velocity, for each of ``{label: Episode}``."""
    return _series_figure(episodes, [("v [m/s]", lambda e: e.command[:, 0]),
                                     (r"$\omega$ [rad/s]", lambda e: e.command[:, 1])],
                          "Fig. 6 equivalent: commanded velocities (dotted: arrival)")


def figure_distance_error(episodes):
    """Fig. 7: the distance error e(t) to the predicted goal, eq. (10)."""
    return _series_figure(episodes, [("e [m]", lambda e: e.errors[:, 0])],
                          "Fig. 7 equivalent: convergence of e(t) (dotted: arrival)")


def figure_alpha(episodes):
    """Fig. 8: the angle alpha(t) between the robot's heading and the line to the goal."""
    return _series_figure(episodes, [(r"$\alpha$ [deg]", lambda e: np.rad2deg(e.errors[:, 1]))],
                          r"Fig. 8 equivalent: convergence of $\alpha$(t) (dotted: arrival)")
