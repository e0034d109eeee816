"""Many episodes: the paper's Table I, the recorded pedestrians, the figures.

Episodes run on the batch engine (:mod:`interception.batch.batch`, equal to the
readable path :func:`~interception.simulation.simulation.simulate` to 1e-9), in worker
processes (two by default, the cores of the target machine), with any of the
sensing's models of the person (``cv``, ``ct``, ``imm``); a camera with more
latency than the batch engine replays, or latency with a model other than
``cv``, runs the readable path. Each
episode returns its metrics (:mod:`interception.simulation.metrics`) with the failure
reason. Every episode is seeded, so a run is reproducible whatever the number
of processes.

Table I compares the controller with and without prediction. "With
prediction" is the default controller (the stand-off goal, predicted with the
time-to-go horizon); "without" is the same with ``predict=False`` (aimed at
the stand-off point in front of where the person is now). The paper's own
design (aimed at the predicted person, fixed horizon n T with n = 50, 1 s at
50 Hz; the paper does not give its n) is reported beside it as design
``paper``. The angle error is the absolute approach-angle error at arrival,
over the runs that arrived; the arrival time over the same runs.
"""

import os

from interception.simulation import metrics
from interception.simulation import simulation
from interception.simulation import scenarios
from interception.batch import batch
from interception.comparison.compare import mean_ci, wilson
from interception.parallel import parallel_map

#: Worker processes by default: the two cores of the target machine.
PROCESSES = 2
#: The controller designs compared: a function of the scenario's controller settings.
DESIGNS = {
    "ours": lambda c: c,
    "paper": lambda c: c.replace(goal="person", horizon_mode="fixed", horizon=50),
}
#: The paper's Table I: angle error (degrees, a range low~high) and arrival time (s),
#: with (True) and without (False) prediction.
PAPER_TABLE_I = {
    "straight": {True: ((0, 0), 8), False: ((0, 3), 14)},
    "sine-low": {True: ((3, 5), 15), False: ((8, 15), 18)},
    "sine-high": {True: ((15, 15), 11), False: ((20, 30), 16)},
    "circle": {True: ((5, 10), 20), False: ((10, 15), 24)},
}


def run_episode(task):
    """One episode: ``task = (scenario, config, perfect)``; returns its metrics
    with ``failure`` (the reason, or None) and the sensing's ``tracked_fraction``."""
    scenario, config, perfect = task
    episode = simulation.simulate(scenario, config, sensing=scenario.sensing(perfect))
    result = dict(episode.metrics)
    result["failure"] = metrics.failure(episode)
    result["seed"] = scenario.seed
    result["tracked_fraction"] = episode.sensing.get("tracked_fraction")
    return result


def run_many(tasks, processes=PROCESSES, label="episodes", progress=True):
    """The results of :func:`run_episode` for each task, in order."""
    tasks = list(tasks)
    processes = max(1, min(int(processes), len(tasks) or 1, os.cpu_count() or 1))
    return parallel_map(run_episode, tasks, processes, progress, label)


def run_tasks(tasks, processes=PROCESSES, label="episodes", progress=True):
    """The results of :func:`run_episode` for each task, in order: on the batch
    engine (the same figures, with any sensing model: cv, ct, imm), or with
    :func:`run_many` where a camera has latency longer than the batch engine
    replays (``batch.latency_steps``) or latency with a model other than ``cv``."""
    tasks = list(tasks)
    if all(_on_batch(*task) for task in tasks):
        return batch.run(tasks, processes=processes, progress=progress, label=label)
    return run_many(tasks, processes, label, progress)


def _on_batch(scenario, config, perfect):
    """Whether the batch engine runs the episode: perfect sensing, any sensing
    model without latency, or the constant-velocity EKF with a latency it
    replays (``batch.latency_steps``)."""
    if perfect or scenario.estimation.camera.latency == 0:
        return True
    if scenario.estimation.model != "cv":
        return False
    task = batch._task((scenario, config, perfect))
    try:
        batch.latency_steps(task.config.T, scenario.estimation.camera.latency, batch.steps(task))
    except ValueError:
        return False
    return True


# ---------------------------------------------------------------- Table I
def table_i(seeds=20, designs=("ours", "paper"), walkers=scenarios.TABLE_I, perfect=False,
            processes=PROCESSES, progress=True, model=None, turn_fade=None):
    """Table I over ``seeds`` seeded runs per row (seeds 0 .. seeds-1, the same
    for every row, so the comparisons are paired). ``model``: the sensing's model
    of the person's motion (``EstimationConfig.model``), ``turn_fade``: the
    controller's (1/s); None: the scenarios'.

    Returns a list of rows: ``{"walker", "design", "prediction",
    "approach_angle_error_deg": {"mean", "std"}, "arrival_time_s": {"mean",
    "std"}, "success_rate", "arrived", "runs", "sensing", "paper":
    {"approach_angle_error_deg": {"low", "high"}, "arrival_time_s"}}``.
    """
    if int(seeds) != seeds or seeds < 2:
        raise ValueError(f"seeds must be a whole number >= 2, got {seeds!r}")
    for d in designs:
        if d not in DESIGNS:
            raise ValueError(f"design must be one of {', '.join(DESIGNS)}, got {d!r}")
    keys, tasks = [], []
    for walker in walkers:
        scenario = _with_model(scenarios.get(walker), model, turn_fade)
        for design in designs:
            for prediction in (True, False):
                config = DESIGNS[design](scenario.controller).replace(predict=prediction)
                keys.append((walker, design, prediction))
                tasks.extend((scenario.replace(seed=seed), config, perfect) for seed in range(int(seeds)))
    results = run_tasks(tasks, processes, "Table I", progress)
    rows = []
    for i, (walker, design, prediction) in enumerate(keys):
        runs = results[i * int(seeds):(i + 1) * int(seeds)]
        arrived = [r for r in runs if r["arrived"]]
        angle = metrics.distribution(None if r["approach_angle_error_deg"] is None
                                     else abs(r["approach_angle_error_deg"]) for r in arrived)
        arrival = metrics.distribution(r["arrival_time_s"] for r in arrived)
        (low, high), paper_arrival = PAPER_TABLE_I.get(walker, {}).get(prediction, ((None, None), None))
        wins = sum(bool(r["intercepted"]) for r in runs)
        rows.append({
            "walker": walker, "design": design, "prediction": prediction,
            "approach_angle_error_deg": {"mean": angle["mean"], "std": angle["std"]},
            "arrival_time_s": {"mean": arrival["mean"], "std": arrival["std"]},
            "success_rate": sum(r["intercepted"] for r in runs) / len(runs),
            "arrived": len(arrived), "runs": len(runs),
            **metrics.tracking_totals(runs),
            "sensing": "perfect" if perfect else "camera-ekf",
            "paper": {"approach_angle_error_deg": {"low": low, "high": high}, "arrival_time_s": paper_arrival},
            # the spread of each figure (compare.wilson, compare.mean_ci): 95 % intervals
            "success_rate_ci95": list(wilson(wins, len(runs))),
            "approach_angle_error_ci95_deg": _interval(angle["mean"], arrived, "approach_angle_error_deg"),
            "arrival_time_ci95_s": _interval(arrival["mean"], arrived, "arrival_time_s"),
        })
    return rows


def _interval(mean, runs, key):
    """[low, high] of the 95 % interval of the mean |runs[key]| (Student t); None for fewer than 2."""
    m, half = mean_ci(None if r[key] is None else abs(r[key]) for r in runs)
    return None if half is None else [m - half, m + half]


def _with_model(scenario, model=None, turn_fade=None):
    """``scenario`` with its sensing's model of the person's motion set to ``model`` and its
    controller's ``turn_fade`` (1/s), each where given."""
    if model is not None:
        scenario = scenario.replace(estimation=scenario.estimation.replace(model=model))
    if turn_fade is not None:
        scenario = scenario.replace(controller=scenario.controller.replace(turn_fade=turn_fade))
    return scenario


def claim(rows):
    """The direction of the paper's claim per walker and design: whether
    prediction gives the smaller mean angle error and the earlier mean arrival.
    ``{(walker, design): {"smaller_angle_error": bool, "earlier_arrival": bool}}``
    (None where a mean is missing)."""
    by = {(r["walker"], r["design"], r["prediction"]): r for r in rows}
    out = {}
    for (walker, design, prediction), with_ in by.items():
        without = by.get((walker, design, False))
        if not prediction or without is None:
            continue

        def less(key):
            a, b = with_[key]["mean"], without[key]["mean"]
            return None if a is None or b is None else bool(a < b)

        out[(walker, design)] = {"smaller_angle_error": less("approach_angle_error_deg"),
                                 "earlier_arrival": less("arrival_time_s")}
    return out


def _fmt(stat, digits=1, ci=None):
    if stat["mean"] is None:
        return "-"
    text = f"{stat['mean']:.{digits}f} ± {stat['std']:.{digits}f}"
    return text if ci is None else text + f" [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"


def _rate(rate, ci):
    low, high = ci
    return f"{100 * rate:.0f} %" + ("" if low is None else f" [{100 * low:.0f}, {100 * high:.0f}]")


def _paper(row):
    p = row["paper"]
    a = p["approach_angle_error_deg"]
    if a["low"] is None:
        return "-", "-"
    angle = f"{a['low']:g}" if a["low"] == a["high"] else f"{a['low']:g}~{a['high']:g}"
    return angle, f"{p['arrival_time_s']:g}"


def table_text(rows, markdown=False):
    """Table I as text (aligned columns) or as a Markdown table."""
    head = ["walker", "design", "prediction", "angle error [deg]", "paper", "arrival [s]", "paper", "success"]
    body = []
    for r in rows:
        paper_angle, paper_arrival = _paper(r)
        body.append([r["walker"], r["design"], "with" if r["prediction"] else "without",
                     _fmt(r["approach_angle_error_deg"], 1, r.get("approach_angle_error_ci95_deg")), paper_angle,
                     _fmt(r["arrival_time_s"], 2, r.get("arrival_time_ci95_s")), paper_arrival,
                     _rate(r["success_rate"], r.get("success_rate_ci95", (None, None)))])
    if markdown:
        lines = ["| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
        lines += ["| " + " | ".join(row) + " |" for row in body]
    else:
        widths = [max(len(x) for x in col) for col in zip(head, *body)]
        lines = ["  ".join(x.ljust(w) for x, w in zip(row, widths)).rstrip() for row in [head, *body]]
    n = rows[0]["runs"] if rows else 0
    lines.append("")
    lines.append(f"mean ± std [95 % interval of the mean, Student t] over {n} seeded runs "
                 f"({rows[0]['sensing'] if rows else ''}); success [95 % Wilson interval]; angle error: "
                 "|approach-angle error| at arrival; paper: Table I of He, Fang, Zhang.")
    lines.append("The paper's claim, with prediction (smaller angle error; earlier arrival):")

    def word(x):
        return "-" if x is None else ("yes" if x else "NO")

    for (walker, design), c in claim(rows).items():
        lines.append(f"  {walker} ({design}): smaller angle error {word(c['smaller_angle_error'])}; "
                     f"earlier arrival {word(c['earlier_arrival'])}")
    return "\n".join(lines)


# ---------------------------------------------------------------- pedestrians
def pedestrian_sweep(path, min_duration=12.0, perfect=False, processes=PROCESSES, progress=True,
                     frame_period=None, model=None, turn_fade=None):
    """Every person of an ``obsmat`` file (or shipped recording, by name) whose
    track lasts ``min_duration`` s or more, intercepted from the
    recorded-person start (seed = person id); the file's clock inferred, or
    ``frame_period`` s per frame; ``model``: the sensing's model of the
    person's motion (``EstimationConfig.model``), ``turn_fade``: the
    controller's (1/s); None: the scenarios'.

    Returns ``{"file", "frame_period_s", "clock", "episodes", "success_rate", "min_distance_m",
    "arrival_time_s": distribution, "approach_angle_error_deg": distribution,
    "failures": [{"person", "reason"}, ...], "failure_counts", "min_duration_s",
    "sensing", "people": [per-person results]}``.
    """
    from interception.people import pedestrians

    clock = pedestrians.clock(path, frame_period)
    ids = pedestrians.people(path, min_duration, frame_period)
    recorded = (scenarios.recorded(path, p, seed=p, min_duration=min_duration, frame_period=frame_period)
                for p in ids)
    tasks = [(s, s.controller, perfect) for s in map(lambda s: _with_model(s, model, turn_fade), recorded)]
    results = run_tasks(tasks, processes, os.path.basename(str(path)), progress)
    summary = metrics.aggregate(results)
    people = []
    for p, r in zip(ids, results):
        people.append({"person": p, "intercepted": r["intercepted"], "reason": r["failure"],
                       "arrival_time_s": r["arrival_time_s"], "approach_angle_error_deg": r["approach_angle_error_deg"],
                       "min_distance_m": r["min_distance_m"], "duration_s": r["duration_s"],
                       **{key: r[key] for key in metrics.TRACKING_KEYS}})
    return {
        "file": str(path),
        "frame_period_s": clock.frame_period_s,
        "clock": clock.as_dict(),
        "episodes": summary["episodes"],
        "success_rate": summary["success_rate"],
        "min_distance_m": summary["min_distance_m"],
        **{key: summary[key] for key in metrics.TRACKING_KEYS},
        "arrival_time_s": summary["arrival_time_s"],
        "approach_angle_error_deg": summary["approach_angle_error_deg"],
        "failures": [{"person": q["person"], "reason": q["reason"]} for q in people if q["reason"]],
        "failure_counts": summary["failure_counts"],
        "min_duration_s": float(min_duration),
        "sensing": "perfect" if perfect else "camera-ekf",
        "people": people,
        "success_rate_ci95": list(wilson(sum(bool(q["intercepted"]) for q in people), summary["episodes"])),
    }


def pedestrian_text(report):
    """The sweep's report as a few lines of text."""
    a, e = report["arrival_time_s"], report["approach_angle_error_deg"]
    lines = [f"{report['file']}: {report['episodes']} people with tracks of {report['min_duration_s']:g} s or more "
             f"({report['sensing']}; frame period {report['frame_period_s']:.4g} s, {report['clock']['source']})"]
    if not report["episodes"]:
        return lines[0] + ": none"
    low, high = report["success_rate_ci95"]
    lines.append(f"  success rate {100 * report['success_rate']:.1f} % "
                 f"({report['episodes'] - len(report['failures'])} of {report['episodes']}; "
                 f"95 % Wilson interval {100 * low:.1f}-{100 * high:.1f} %)")
    if a["n"]:
        lines.append(f"  arrival time: median {a['median']:.2f} s (10-90 %: {a['p10']:.2f}-{a['p90']:.2f} s), "
                     f"mean {a['mean']:.2f} ± {a['std']:.2f} s over {a['n']} arrivals")
    if e["n"]:
        lines.append(f"  |approach-angle error|: median {e['median']:.1f} deg (10-90 %: {e['p10']:.1f}-{e['p90']:.1f}), "
                     f"max {e['max']:.1f} deg")
    lines.append(f"  closest approach over all episodes {report['min_distance_m']:.3f} m")
    counts = ", ".join(f"{k} {v}" for k, v in report["failure_counts"].items() if v)
    lines.append(f"  failures: {counts or 'none'}")
    for f in report["failures"]:
        lines.append(f"    person {f['person']}: {f['reason']}")
    return "\n".join(lines)


# ---------------------------------------------------------------- figures
def figure_episodes(seed=0):
    """The episodes the figures show (camera + EKF, and perfect sensing for Figs. 6-8)."""
    out = {}
    for walker in ("straight", "sine-low"):
        s = scenarios.get(walker).replace(seed=seed)
        for prediction in (True, False):
            config = s.controller.replace(predict=prediction)
            out[(walker, prediction)] = simulation.simulate(s, config, sensing=s.sensing())
    s = scenarios.get("straight").replace(seed=seed)
    out[("straight", "perfect")] = simulation.simulate(s, sensing=s.sensing(perfect=True))
    return out


def write_figures(directory, seed=0):
    """Fig. 4 and Figs. 6-8 equivalents as PNG and SVG in ``directory``; returns the paths."""
    import pathlib

    from interception import plotting

    directory = pathlib.Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    ep = figure_episodes(seed)
    pair = {"perfect sensing": ep[("straight", "perfect")], "camera + EKF": ep[("straight", True)]}
    figures = {
        "fig4_angle_errors": plotting.figure_angle_errors(
            {"straight": {"with prediction": ep[("straight", True)], "without prediction": ep[("straight", False)]},
             "sine-low": {"with prediction": ep[("sine-low", True)], "without prediction": ep[("sine-low", False)]}}),
        "fig6_velocities": plotting.figure_velocities(pair),
        "fig7_distance_error": plotting.figure_distance_error(pair),
        "fig8_alpha": plotting.figure_alpha(pair),
    }
    paths = []
    for name, fig in figures.items():
        for ext in ("png", "svg"):
            path = directory / f"{name}.{ext}"
            fig.savefig(path, dpi=110)
            paths.append(path)
        plotting.plt.close(fig)
    return paths
