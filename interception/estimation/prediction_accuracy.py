"""How well the estimators predict where recorded people walk: ADE and FDE.

The measure of the pedestrian-prediction literature (Alahi et al. 2016,
Gupta et al. 2018, Schöller et al. 2020): every window of 20 consecutive
samples (0.4 s apart) of every track; the first 8 (3.2 s) are observed, the
next 12 (4.8 s) predicted. The average displacement error (ADE) is the mean
distance between prediction and truth over the 12 predicted samples, the
final displacement error (FDE) the distance at the last one; both are
averaged over all windows. The distance at the horizons the controller uses
(its time to go is a few seconds) is reported too.

The observer stands still at the origin, so F_R is the recording's frame, and
the filters see each observed position as a Cartesian detection with the
default noise of :class:`~interception.estimation.ekf.FilterConfig`. Predictors:

* ``"cv-last"``: the constant-velocity model of Schöller et al.: the last
  observed position and the velocity of the last observed step, no filter;
* ``"cv-ekf"``: :class:`~interception.estimation.ekf.TargetEKF` (eq. 7), then eq. (8);
* ``"ct"``: the turning walker's EKF alone, then the prediction along the arc;
* ``"imm"``: :class:`~interception.estimation.imm.TurningIMM`, its models' predictions mixed.
"""

import numpy as np

from interception import generated as G
from interception.estimation.ekf import FilterConfig, TargetEKF
from interception.estimation.imm import IMMConfig, TurningIMM

PREDICTORS = ("cv-last", "cv-ekf", "ct", "imm")
OBSERVED, PREDICTED, PERIOD = 8, 12, 0.4
#: Horizons reported beside ADE/FDE, s (samples 3, 6, 9, 12 of the prediction).
HORIZONS = (1.2, 2.4, 3.6, 4.8)


def windows(track, observed=OBSERVED, predicted=PREDICTED, period=PERIOD):
    """All windows of observed + predicted consecutive samples of a track, as
    arrays [observed + predicted, 2]; samples must be ``period`` apart."""
    n = observed + predicted
    t, xy = np.asarray(track.t), np.asarray(track.xy)
    regular = np.isclose(np.diff(t), period, atol=1e-6)
    for k in range(len(t) - n + 1):
        if regular[k:k + n - 1].all():
            yield xy[k:k + n]


def _filter(name, imm_config, filter_config):
    if name == "cv-ekf":
        return TargetEKF(filter_config)
    models = ("ct",) if name == "ct" else ("cv", "ct")
    return TurningIMM((imm_config or IMMConfig()).replace(filter=filter_config, models=models))


def predict(name, observed, steps=PREDICTED, period=PERIOD, imm_config=None, filter_config=None):
    """The predicted positions [steps, 2] after the observed ones [n, 2], ``period`` apart."""
    observed = np.asarray(observed, float)
    taus = period * np.arange(1, steps + 1)
    if name == "cv-last":
        velocity = (observed[-1] - observed[-2]) / period
        return observed[-1] + np.outer(taus, velocity)
    if name not in PREDICTORS:
        raise ValueError(f"predictor must be one of {', '.join(PREDICTORS)}, got {name!r}")
    f = _filter(name, imm_config, filter_config or FilterConfig(measurement="cartesian"))
    for k, z in enumerate(observed):
        if k:
            f.predict(0.0, 0.0, period)
        f.update(z)
    if name == "cv-ekf":
        x1, x2, vx, vy = f.estimate()
        return np.array([[float(o) for o in G.predict_goal(x1, x2, vx, vy, tau)] for tau in taus])
    return np.array([f.predict_position(tau) for tau in taus])


def errors(tracks, name, **kwargs):
    """Displacement errors [windows, PREDICTED] of one predictor over all windows of the tracks."""
    rows = []
    for track in tracks:
        for w in windows(track):
            rows.append(np.hypot(*(predict(name, w[:OBSERVED], **kwargs) - w[OBSERVED:]).T))
    return np.array(rows).reshape(-1, PREDICTED)


def summary(err):
    """{"windows", "ADE", "FDE", "at_<h>s" for each of HORIZONS} of an error array, m."""
    out = {"windows": int(err.shape[0]), "ADE": float(err.mean()), "FDE": float(err[:, -1].mean())}
    for h in HORIZONS:
        out[f"at_{h:g}s"] = float(err[:, int(round(h / PERIOD)) - 1].mean())
    return out


def table(tracks_by_file, predictors=PREDICTORS, **kwargs):
    """[{file, predictor, windows, ADE, FDE, at_...}] for each file and predictor."""
    return [{"file": file, "predictor": name, **summary(errors(tracks, name, **kwargs))}
            for file, tracks in tracks_by_file.items() for name in predictors]


def main(argv=None):
    """``python -m interception.estimation.prediction_accuracy FILE...``: the table for obsmat files, as JSON."""
    import argparse
    import json
    import pathlib

    from interception.people import pedestrians

    parser = argparse.ArgumentParser(prog="python -m interception.estimation.prediction_accuracy", description=main.__doc__)
    parser.add_argument("files", nargs="+", help="ETH/UCY obsmat files")
    parser.add_argument("--predictors", nargs="+", default=list(PREDICTORS), choices=PREDICTORS)
    args = parser.parse_args(argv)
    try:
        tracks = {pathlib.Path(f).name: list(pedestrians.load(f).values()) for f in args.files}
    except ValueError as exc:
        parser.error(str(exc))
    print(json.dumps(table(tracks, args.predictors), indent=1))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
