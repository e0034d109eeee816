"""Parameter sweeps on the batch engine: a grid or a random sample.

A sweep varies some of ``PARAMETERS`` (gains, horizon, approach angle, speeds,
camera noise, the filter's q) over one or more scenarios, runs every
combination with seeds 0 .. N-1 (the same seeds for every combination, so
comparisons are paired) through :func:`~interception.batch.batch.run`, with the camera's
estimator of the person's motion ``model`` (``cv``: eq. 7's EKF, ``ct``: the
turning walker's, ``imm``: both, whose turn rate the goal is predicted with),
and returns one row per episode: the scenario, the seed, the parameter values and the episode's
metrics. The rows go to a CSV file (or Parquet, when pyarrow is installed and
the file name ends in ``.parquet``); :func:`summary` aggregates them overall
and per combination, with :func:`~interception.simulation.metrics.aggregate`.

Values of a parameter (``NAME=VALUES``):

* ``1,1.5,2``: these values (a grid takes each; a random sample picks one);
* ``0.5:3:6``: 6 values from 0.5 to 3 evenly spaced (a random sample draws
  uniformly from [0.5, 3]); ``0.5:3``: the interval, for a random sample only.
"""

import csv
import itertools
import pathlib
import time

import numpy as np

from interception import validation as check
from interception.estimation.imm import SENSING_MODELS
from interception.simulation import metrics
from interception.simulation import scenarios
from interception.batch import batch

#: What a sweep can vary: name -> (part, attribute, description). Parts: the
#: controller (ControllerConfig), the walker (its speed), the camera
#: (CameraConfig) and the filter (FilterConfig).
PARAMETERS = {
    "k1": ("controller", "k1", "gain k1 of eq. (14), 1/s"),
    "k2": ("controller", "k2", "gain k2 of eq. (14), 1/s"),
    "beta": ("controller", "beta", "approach angle, rad"),
    "horizon": ("controller", "horizon", "fixed prediction horizon n, samples (instead of the time to go)"),
    "v_plan": ("controller", "v_plan", "speed assumed for the time to go, m/s"),
    "tau_max": ("controller", "tau_max", "longest prediction, s"),
    "v_max": ("controller", "v_max", "linear speed limit, m/s"),
    "omega_max": ("controller", "omega_max", "angular speed limit, rad/s"),
    "d_stop": ("controller", "d_stop", "stand-off distance, m"),
    "predict": ("controller", "predict", "1 with prediction, 0 without"),
    "speed": ("walker", "speed", "the person's walking speed, m/s"),
    "rate": ("camera", "rate", "camera frame rate, Hz"),
    "sigma_bearing": ("camera", "sigma_bearing", "bearing noise, rad"),
    "sigma_depth0": ("camera", "sigma_depth0", "depth noise floor, m"),
    "depth_fraction": ("camera", "depth_fraction", "depth noise per metre of range"),
    "p_miss": ("camera", "p_miss", "probability of a missed detection"),
    "p_outlier": ("camera", "p_outlier", "probability of a false detection"),
    "q": ("filter", "q", "the filter's process noise intensity, m^2/s^3"),
}
_INTEGER = {"horizon", "predict"}
#: The columns of a result row after the scenario, the seed and the parameters.
RESULTS = ("intercepted", "arrived", "arrival_time_s", "approach_angle_error_deg", "heading_error_deg",
           "min_distance_m", "path_length_m", "duration_s", "failure", "tracked_fraction",
           "min_distance_robot_moving_m", "blind_driving_s", "track_lost_s", "phantom_s")


class Values:
    """The values of one parameter: a list, or an interval (with a grid count)."""

    def __init__(self, name, values=None, low=None, high=None, count=None):
        self.name, self.values, self.low, self.high, self.count = name, values, low, high, count

    def grid(self):
        if self.values is not None:
            return list(self.values)
        if self.count is None:
            raise ValueError(f"{self.name}: an interval {self.low:g}:{self.high:g} needs a count for a grid "
                             f"(LOW:HIGH:COUNT), or use --random")
        values = np.linspace(self.low, self.high, self.count)
        return [int(round(v)) for v in values] if self.name in _INTEGER else [float(v) for v in values]

    def draw(self, rng):
        if self.values is not None:
            return self.values[int(rng.integers(len(self.values)))]
        if self.name in _INTEGER:
            return int(rng.integers(int(np.ceil(self.low)), int(np.floor(self.high)) + 1))
        return float(rng.uniform(self.low, self.high))


def parse(specs):
    """``["k1=0.5:3:6", "beta=0,0.3"]`` -> {name: Values}, in the order given.

    Raises
    ------
    ValueError
        An unknown name, a name given twice, or values that are not numbers.
    """
    out = {}
    for spec in specs:
        name, sep, text = spec.partition("=")
        name = name.strip()
        if not sep or not text.strip():
            raise ValueError(f"--param must be NAME=VALUES (e.g. k1=0.5:3:6 or k1=1,2), got {spec!r}")
        if name not in PARAMETERS:
            raise ValueError(f"--param: the parameter must be one of {', '.join(PARAMETERS)}, got {name!r}")
        if name in out:
            raise ValueError(f"--param: {name} is given twice")
        out[name] = _values(name, text.strip())
    return out


def _number(name, text):
    try:
        x = float(text)
    except ValueError:
        x = float("nan")
    if not np.isfinite(x):
        raise ValueError(f"--param {name}: values must be finite numbers, got {text!r}")
    if name in _INTEGER:
        if x != int(x) or x < 0:
            raise ValueError(f"--param {name}: values must be whole numbers >= 0, got {text!r}")
        return int(x)
    return x


def _values(name, text):
    if ":" in text:
        parts = text.split(":")
        if len(parts) not in (2, 3):
            raise ValueError(f"--param {name}: an interval is LOW:HIGH or LOW:HIGH:COUNT, got {text!r}")
        low, high = (_number(name, p) for p in parts[:2])
        if high < low:
            raise ValueError(f"--param {name}: LOW must not exceed HIGH, got {text!r}")
        count = None
        if len(parts) == 3:
            try:
                count = int(parts[2])
            except ValueError:
                count = 0
            if count < 1:
                raise ValueError(f"--param {name}: COUNT must be a whole number >= 1, got {parts[2]!r}")
        return Values(name, low=low, high=high, count=count)
    return Values(name, values=[_number(name, p) for p in text.split(",")])


def combinations(specs, random=None, sample_seed=0):
    """The parameter combinations: the full grid, or ``random`` draws (seeded)."""
    if random is None:
        names = list(specs)
        return [dict(zip(names, c)) for c in itertools.product(*(specs[n].grid() for n in names))]
    rng = np.random.default_rng(sample_seed)
    return [{n: v.draw(rng) for n, v in specs.items()} for _ in range(int(random))]


def apply(scenario, values):
    """The scenario and controller with ``values`` set (each checked by its
    configuration: a ValueError names the parameter and its range)."""
    config, estimation = scenario.controller, scenario.estimation
    parts = {"controller": {}, "camera": {}, "filter": {}}
    for name, value in values.items():
        part, attribute, _ = PARAMETERS[name]
        if part == "walker":
            scenario = scenario.with_speed(value)
        else:
            parts[part][attribute] = value
    if "horizon" in parts["controller"]:
        parts["controller"]["horizon_mode"] = "fixed"
    if "predict" in parts["controller"]:
        parts["controller"]["predict"] = bool(parts["controller"]["predict"])
    config = config.replace(**parts["controller"])
    estimation = estimation.replace(camera=estimation.camera.replace(**parts["camera"]),
                                    filter=estimation.filter.replace(**parts["filter"]))
    return scenario.replace(controller=config, estimation=estimation), config


def run(targets=(scenarios.DEFAULT,), specs=None, seeds=10, random=None, sample_seed=0, perfect=False,
        engine="auto", processes=1, scheduler=None, progress=True, model=None, turn_fade=None):
    """Run a sweep; returns ``(rows, info)``: one row per episode (``target``,
    ``seed``, the parameters, ``RESULTS``) and ``{"combinations", "episodes",
    "elapsed_s", "episodes_per_s", "prediction_model", ...}``. ``model``: the
    camera's estimator of the person's motion (``EstimationConfig.model``); only
    ``cv`` with ``perfect``, which has no estimator; ``turn_fade``: the controller's
    (1/s), before ``specs``; None: the scenarios'."""
    specs = specs or {}
    if int(seeds) != seeds or seeds < 1:
        raise ValueError(f"seeds must be a whole number >= 1, got {seeds!r}")
    if model is not None:
        check.choice("model", model, SENSING_MODELS)
    if perfect and model not in (None, "cv"):
        raise ValueError(f"model {model!r} is the camera's estimator; with perfect sensing it must be 'cv'")
    combos = combinations(specs, random, sample_seed)
    tasks, keys, models = [], [], set()
    for target in targets:
        base = scenarios.get(target)
        if model is not None:
            base = base.replace(estimation=base.estimation.replace(model=model))
        if turn_fade is not None:
            base = base.replace(controller=base.controller.replace(turn_fade=turn_fade))
        models.add(base.estimation.model)
        for values in combos:
            scenario, config = apply(base, values)
            for seed in range(int(seeds)):
                tasks.append((scenario.replace(seed=seed), config, perfect))
                keys.append((target, seed, values))
    start = time.perf_counter()
    results = batch.run(tasks, engine, processes, progress, "sweep", scheduler)
    elapsed = time.perf_counter() - start
    rows = [{"target": target, "seed": seed, **values, **{k: r[k] for k in RESULTS}}
            for (target, seed, values), r in zip(keys, results)]
    info = {"targets": list(targets), "parameters": list(specs), "combinations": len(combos), "seeds": int(seeds),
            "episodes": len(rows), "elapsed_s": elapsed, "episodes_per_s": len(rows) / elapsed if elapsed else None,
            "sensing": "perfect" if perfect else "camera-ekf", "prediction_model": None if perfect else ",".join(sorted(models)),
            "where": f"Dask scheduler {scheduler}" if scheduler is not None else f"{processes} processes"}
    return rows, info


def check_output(path):
    """``path`` as a Path, or a ValueError if the rows could not be written there
    (checked before a sweep starts)."""
    path = pathlib.Path(path)
    if not path.parent.is_dir():
        raise ValueError(f"output: the folder {str(path.parent)!r} does not exist")
    if path.is_dir():
        raise ValueError(f"output must be a file name, got the folder {str(path)!r}")
    if path.suffix == ".parquet":
        try:
            import pyarrow  # noqa: F401
        except ImportError:
            raise ValueError("output: a .parquet file needs pyarrow (pip install pyarrow); or give a .csv name") \
                from None
    return path


def write(rows, path):
    """Write the rows to ``path``: CSV, or Parquet for a ``.parquet`` name."""
    path = check_output(path)
    columns = list(rows[0]) if rows else ["target", "seed", *RESULTS]
    if path.suffix == ".parquet":
        import pyarrow as pa
        import pyarrow.parquet as pq

        pq.write_table(pa.Table.from_pylist(rows), path)
        return path
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, columns)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None else v for k, v in row.items()})
    return path


def summary(rows, parameters):
    """Figures over all rows (:func:`~interception.simulation.metrics.aggregate`) and per target and
    combination: episodes, success rate, mean and std of arrival time and of
    |approach-angle error| (degrees)."""
    def stats(group):
        a = metrics.aggregate(group)
        return {"episodes": a["episodes"], "success_rate": a["success_rate"],
                "arrival_time_s": {k: a["arrival_time_s"][k] for k in ("mean", "std")},
                "approach_angle_error_deg": {k: a["approach_angle_error_deg"][k] for k in ("mean", "std")},
                "min_distance_m": a["min_distance_m"]}

    groups = {}
    for row in rows:
        groups.setdefault((row["target"], *(row[p] for p in parameters)), []).append(row)
    by = [{"target": key[0], **dict(zip(parameters, key[1:])), **stats(group)} for key, group in groups.items()]
    return {"overall": metrics.aggregate(rows), "combinations": by}


def text(info, report, output):
    """The summary as a few lines."""
    o = report["overall"]
    a, e = o["arrival_time_s"], o["approach_angle_error_deg"]
    rate = info["episodes_per_s"]
    model = info.get("prediction_model")
    sensing = info["sensing"] + ("" if model in (None, "cv") else f", {model} model")
    lines = [f"sweep: {info['episodes']} episodes ({info['combinations']} combinations x {info['seeds']} seeds x "
             f"{len(info['targets'])} scenarios, {sensing}) in {info['elapsed_s']:.1f} s"
             + (f" ({rate:.0f} episodes/s, {info['where']})" if rate else "") + f"; rows in {output}"]
    if o["episodes"]:
        lines.append(f"  success rate {100 * o['success_rate']:.1f} %; closest approach {o['min_distance_m']:.3f} m")
    if a["n"]:
        lines.append(f"  arrival time: median {a['median']:.2f} s (10-90 %: {a['p10']:.2f}-{a['p90']:.2f} s)")
    if e["n"]:
        lines.append(f"  |approach-angle error|: median {e['median']:.1f} deg (10-90 %: {e['p10']:.1f}-"
                     f"{e['p90']:.1f} deg)")
    counts = ", ".join(f"{k} {v}" for k, v in o["failure_counts"].items() if v)
    lines.append(f"  failures: {counts or 'none'}")
    by = report["combinations"]
    if len(by) > 1:
        def key(c):
            arrival = c["arrival_time_s"]["mean"]
            return (-(c["success_rate"] or 0.0), np.inf if arrival is None else arrival)
        ranked = sorted(by, key=key)
        shown = ranked if len(ranked) <= 6 else ranked[:3] + ranked[-3:]
        lines.append("  combinations (success rate, mean arrival time)"
                     + ("; the best 3 and the worst 3:" if len(ranked) > 6 else ":"))
        for c in shown:
            settings = " ".join(f"{p}={c[p]:g}" for p in info["parameters"])
            arrival = c["arrival_time_s"]["mean"]
            lines.append(f"    {c['target']} {settings}: {100 * c['success_rate']:.0f} %, "
                         + ("-" if arrival is None else f"{arrival:.2f} s"))
    return "\n".join(lines)
