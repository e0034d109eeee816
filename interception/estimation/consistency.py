"""Consistency of the person estimators: NEES and NIS over Monte-Carlo runs.

A filter is consistent when its errors are as large as its covariance says:
the normalised estimation error squared (NEES) of an n-dimensional state is
chi-square with n degrees of freedom, the normalised innovation squared (NIS)
of a 2-D detection chi-square with 2 (Bar-Shalom et al. 2001, sec. 5.4). Over
R runs, the average at one time step lies in the two-sided 95 % band of
chi2(n R) / R when the filter is consistent.

The runs: a robot driving and turning (v = 0.4 m/s, omega = 0.25 sin(0.3 t)
rad/s) watches a person through the camera's range-bearing noise model (the
default :class:`~interception.estimation.ekf.FilterConfig`) at 15 Hz for ``duration``
seconds, from 6 m ahead of the person and 3 m to their left. The truth is the
walker in the world frame seen through the generated eq. (3); each run draws
its own detection noise. The NEES is taken on the four states all the filters
share, [v_tx^R, v_ty^R, xi1, xi2] (the IMM's covariance is a mixture's, so
its NEES is the usual approximate test), from ``settle`` seconds on.
"""

import numpy as np
from scipy.stats import chi2

from interception import generated as G
from interception.estimation.ekf import FilterConfig, TargetEKF
from interception.estimation.imm import MODEL_SETS, IMMConfig, TurningIMM
from interception.people.walkers import CircleWalker, SineWalker, UTurnWalker

FILTERS = ("cv-ekf", "ct", "imm", "imm3")
RATE = 15.0


def walkers():
    """The simulated people who turn: {name: walker}."""
    return {"circle": CircleWalker(speed=1.2, radius=4.0),
            "sine": SineWalker(speed=1.1, amplitude=1.0, frequency=0.15),
            "u-turn": UTurnWalker(speed=1.2, turn_after=4.0, radius=1.0)}


def make_filter(name, imm_config=None, filter_config=None):
    fc = filter_config or FilterConfig()
    if name == "cv-ekf":
        return TargetEKF(fc)
    if name not in FILTERS:
        raise ValueError(f"filter must be one of {', '.join(FILTERS)}, got {name!r}")
    return TurningIMM((imm_config or IMMConfig()).replace(filter=fc, models=MODEL_SETS[name]))


def start(walker, ahead=6.0, side=3.0):
    """The robot's start pose: ``ahead`` m along the person's initial velocity, ``side`` m
    to their left, facing across their path."""
    p, u = walker.state(0.0)
    heading = float(np.arctan2(u[1], u[0])) if np.hypot(*u) > 0 else 0.0
    a, n = np.array([np.cos(heading), np.sin(heading)]), np.array([-np.sin(heading), np.cos(heading)])
    xy = p + ahead * a + side * n
    return np.array([xy[0], xy[1], np.arctan2(-n[1], -n[0])])


def _detect(rng, s, noise):
    """A range-bearing detection of the relative state s = [xi1, xi2, ...]; None (a miss)
    when the noise would make the depth <= 0 (a person at the robot)."""
    depth, bearing = np.hypot(s[0], s[1]), np.arctan2(s[1], s[0])
    sd0, cd, sb = noise
    z = np.array([depth + rng.normal() * np.sqrt(sd0 ** 2 + (cd * depth) ** 2), bearing + rng.normal() * sb])
    return z if z[0] > 0 else None


def run(walker, name, seed, duration=20.0, imm_config=None, filter_config=None):
    """One run: (times, NEES per step (4 dof), NIS per detection (2 dof), position error per step)."""
    rng = np.random.default_rng(seed)
    f = make_filter(name, imm_config, filter_config)
    noise = (filter_config or FilterConfig()).noise
    T = 1.0 / RATE
    pose = start(walker)
    times, nees, nis, pos = [], [], [], []
    for k in range(int(round(duration * RATE)) + 1):
        t = k * T
        v, omega = 0.4, 0.25 * np.sin(0.3 * t)
        if k:
            f.predict(v_prev, w_prev, T)
            pose = np.array([float(o) for o in G.unicycle_step(*pose, v_prev, w_prev, T)])
        p, u = walker.state(t)
        s = np.array([float(o) for o in G.relative_state(*pose, *p, *u)])  # xi1, xi2, vtx, vty
        result = f.update(_detect(rng, s, noise))
        if np.isfinite(result.nis):
            nis.append(result.nis)
        truth = np.array([s[2], s[3], s[0], s[1]])
        err = f.x[:4] - truth
        nees.append(float(err @ np.linalg.solve(f.P[:4, :4], err)))
        pos.append(float(np.hypot(*err[2:])))
        times.append(t)
        v_prev, w_prev = v, omega
    return np.array(times), np.array(nees), np.array(nis), np.array(pos)


def band(dof, runs, p=0.95):
    """The two-sided chi-square band of an average over ``runs`` of a dof-dimensional NEES or NIS."""
    return tuple(float(b) for b in chi2.ppf([(1 - p) / 2, (1 + p) / 2], dof * runs) / runs)


def monte_carlo(walker_list, name, settle=2.0, duration=20.0, seed=0, **kwargs):
    """NEES and NIS of one filter over runs (one run per walker of the list, its own seed).

    Returns {"runs", "NEES", "NEES_band", "NEES_in_band", "NIS", "NIS_band",
    "NIS_in_band", "position_rmse"}: the time average of the run-averaged NEES
    (4 dof) and NIS (2 dof), the fraction of time steps whose run average lies in
    the 95 % band, and the RMS position error, m, from ``settle`` s on.
    """
    outs = [run(w, name, seed + i, duration, **kwargs) for i, w in enumerate(walker_list)]
    times = outs[0][0]
    keep = times >= settle
    nees = np.array([o[1] for o in outs])[:, keep].mean(axis=0)
    n_nis = min(len(o[2]) for o in outs)
    first = int(np.searchsorted(times, settle))
    nis = np.array([o[2][:n_nis] for o in outs])[:, first:].mean(axis=0)
    runs = len(outs)
    b4, b2 = band(4, runs), band(2, runs)
    pos = np.array([o[3] for o in outs])[:, keep]
    return {"runs": runs, "NEES": float(nees.mean()), "NEES_band": b4,
            "NEES_in_band": float(np.mean((nees >= b4[0]) & (nees <= b4[1]))),
            "NIS": float(nis.mean()), "NIS_band": b2, "NIS_in_band": float(np.mean((nis >= b2[0]) & (nis <= b2[1]))),
            "position_rmse": float(np.sqrt(np.mean(pos ** 2)))}
