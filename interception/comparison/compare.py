"""How the interceptors compare: on the same walkers, the same recorded people, against the oracle.

Rows are interceptors (:mod:`interception.interceptors`), one per scenario:
a synthetic walker over seeds 0 .. seeds-1 (camera + EKF; the same seeds for
every interceptor, so the comparison is paired), or a recorded file over its
people whose tracks last ``min_duration`` s or more (seed = person id). Per
row: the success rate (an interception as :mod:`interception.simulation.metrics` defines
it) with its 95 % Wilson interval; the mean arrival time with its 95 %
confidence interval and, for a synthetic walker, its ratio to the oracle's
minimum arrival time (:mod:`interception.comparison.oracle`, mode ``"pose"``; for a
recorded file the mean of each person's ratio, over the people it reaches); the mean
|approach-angle error| at arrival with its interval; the closest true distance
over all episodes; the control effort (the integral of omega^2 over the
episode and the path length, means). For a recorded file, the oracle's rate:
the share of the people it reaches before their track ends.

The oracle's rate is a lower bound of what is possible, not an upper one: a
person it finds no solution for may still be reachable (ipopt is a local
solver). Where it does find one, the solution is certified by simulation.

Every closed-form interceptor (ours and the paper's design with and without
prediction, pursuit, PNG, impact-angle) runs on the batch engine
(:mod:`interception.batch.batch`, the interceptor's casadi Function in the step;
equal to ``simulate(controller=...)`` to 1e-9); the MPC, a solver in Python,
runs through :func:`interception.simulation.simulation.simulate` with its controller
object, one episode at a time, and is by far the slowest row.
"""

import math
import os
import pathlib

import numpy as np

from interception.people import pedestrians
from interception.simulation import metrics
from interception.simulation import simulation
from interception.simulation import scenarios
from interception.batch import batch
from interception.comparison import oracle
from interception import interceptors
from interception.comparison import oracle_record
from interception.parallel import parallel_map

#: The recorded files compared by default: the shipped recordings, by name.
RECORDINGS = tuple(pedestrians.RECORDINGS)
#: The interceptors compared by default.
DEFAULT_INTERCEPTORS = interceptors.NAMES
#: Tracks at least this long, s.
MIN_DURATION = 12.0
#: z of the 95 % intervals.
Z95 = 1.959963984540054


def recordings():
    """The paths of the default recorded files (:data:`interception.people.pedestrians.RECORDINGS`)."""
    return [pedestrians.recording(name) for name in RECORDINGS]


def wilson(successes, n, z=Z95):
    """The Wilson score interval (low, high) of a success rate."""
    if n == 0:
        return (None, None)
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def mean_ci(values):
    """(mean, half-width of the 95 % interval) of a sample (Student t); (None, None) if empty."""
    x = np.array([v for v in values if v is not None], float)
    if x.size == 0:
        return None, None
    if x.size == 1:
        return float(x[0]), None
    from scipy import stats

    return float(x.mean()), float(stats.t.ppf(0.975, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))


def _episode_figures(ep):
    """The figures of one episode that a row needs."""
    m = ep.metrics
    dt = np.diff(ep.t, append=ep.t[-1])
    return {"intercepted": m["intercepted"], "arrived": m["arrived"], "arrival_time_s": m["arrival_time_s"],
            "approach_angle_error_deg": m["approach_angle_error_deg"], "min_distance_m": m["min_distance_m"],
            "omega_squared": float(np.sum(ep.command[:, 1] ** 2 * dt)), "path_length_m": m["path_length_m"]}


def _python_episode(task):
    """One episode through simulate with the interceptor's controller (a worker's task)."""
    name, scenario, perfect, keep_path = task
    spec = interceptors.get(name)
    config = spec.configure(scenario.controller)
    sensing = scenario.sensing(perfect)
    # the interceptor runs in the closed loop as ours does: narrowed to the camera (as the batch engine)
    ctrl = spec.controller(simulation.fitted_to_sensing(scenario.controller, sensing))
    ep = simulation.simulate(scenario, config, sensing=sensing, controller=ctrl)
    out = _episode_figures(ep)
    if hasattr(ctrl, "timing"):
        out["solve_times"] = list(ctrl.solve_times)
        out["fallbacks"] = ctrl.fallbacks
        out["period"] = ctrl.every * config.T
    if keep_path:
        out["path"] = ep.pose[:, :2].tolist()
    return out


def _batch_part(job):
    """The figures of episodes on the batch engine (a worker's task): ``job =
    (name, [(scenario, keep_path)], perfect)``."""
    name, part, perfect = job
    tasks = [batch.Task(s, None, perfect, name) for s, _ in part]
    out = []
    for (_, keep), ep in zip(part, batch.run_batch(tasks, rows=True)):
        r = _episode_figures(ep)
        if keep:
            r["path"] = ep.pose[:, :2].tolist()
        out.append(r)
    return out


def _batch_episodes(name, tasks, perfect, processes):
    """:func:`_batch_part` over ``tasks``, split between ``processes`` worker processes."""
    for key in {batch.variant(batch._task(batch.Task(s, None, perfect, name))) for s, _ in tasks}:
        batch.chunk(key, True)  # build (or load) before the workers start
    processes = max(1, min(int(processes), len(tasks)))
    size = min(batch.BATCH, math.ceil(len(tasks) / processes))
    jobs = [(name, tasks[i:i + size], perfect) for i in range(0, len(tasks), size)]
    return [r for part in parallel_map(_batch_part, jobs, processes) for r in part]


def _run(name, tasks, perfect, processes):
    """The figures of the episodes ``tasks`` ([(scenario, keep_path)]) with interceptor ``name``:
    on the batch engine for a casadi Function, through simulate for the MPC."""
    if interceptors.get(name).function is not None:
        return _batch_episodes(name, tasks, perfect, processes)
    jobs = [(name, s, perfect, keep) for s, keep in tasks]
    processes = max(1, min(int(processes), len(jobs)))
    return parallel_map(_python_episode, jobs, processes, chunksize=max(1, len(jobs) // (4 * processes)))


def oracles(scenario_list, processes=1, record=True):
    """:func:`interception.comparison.oracle.solve` of each scenario (cached), in ``processes`` worker processes;
    with ``record``, the shipped recordings' people are read from :mod:`interception.comparison.oracle_record`
    where it holds them (then without the oracle's path)."""
    scenario_list = list(scenario_list)
    results = [oracle_record.lookup(s) if record else None for s in scenario_list]
    missing = [i for i, r in enumerate(results) if r is None]
    solved = parallel_map(oracle.solve, [scenario_list[i] for i in missing], max(1, min(int(processes),
                                                                                       len(missing) or 1)))
    for i, r in zip(missing, solved):
        results[i] = r
    return results


def _row(name, label, runs, bound=None, oracle_rate=None, bounds=None):
    n = len(runs)
    wins = sum(bool(r["intercepted"]) for r in runs)
    arrivals = [r["arrival_time_s"] for r in runs if r["arrived"]]
    angles = [abs(r["approach_angle_error_deg"]) for r in runs
              if r["arrived"] and r["approach_angle_error_deg"] is not None]
    arrival, arrival_ci = mean_ci(arrivals)
    angle, angle_ci = mean_ci(angles)
    # the mean of arrival / oracle over the arrivals with a certified oracle (one bound, or one per person)
    bounds = [bound] * n if bounds is None else bounds
    ratios = [r["arrival_time_s"] / b for r, b in zip(runs, bounds) if r["arrived"] and b is not None]
    ratio = float(np.mean(ratios)) if ratios else None
    low, high = wilson(wins, n)
    row = {
        "interceptor": name, "scenario": label, "episodes": n,
        "success_rate": wins / n if n else None, "success_rate_ci95": [low, high],
        "oracle_success_rate": oracle_rate,
        "arrival_time_s": arrival, "arrival_time_ci95_s": arrival_ci, "arrived": len(arrivals),
        "bound_time_s": bound, "arrival_ratio_to_bound": ratio,
        "approach_angle_error_deg": angle, "approach_angle_error_ci95_deg": angle_ci,
        "min_distance_m": min((r["min_distance_m"] for r in runs), default=None),
        "control_effort": {"omega_squared_rad2_per_s": float(np.mean([r["omega_squared"] for r in runs])),
                           "path_length_m": float(np.mean([r["path_length_m"] for r in runs]))},
    }
    times = [t for r in runs for t in r.get("solve_times", ())]
    if times:
        t = np.array(times)
        row["solve_time_s"] = {"solves": int(t.size), "median": float(np.median(t)),
                               "p99": float(np.percentile(t, 99)), "max": float(t.max()),
                               "period": max(r.get("period", 0.0) for r in runs),
                               "fallbacks": int(sum(r.get("fallbacks", 0) for r in runs)),
                               "p95": float(np.percentile(t, 95))}
    return row


def compare(names=scenarios.TABLE_I, tracks=None, interceptor_names=DEFAULT_INTERCEPTORS, seeds=20,
            min_duration=MIN_DURATION, perfect=False, processes=1, plots=None, model=None, record=True):
    """The comparison (module docstring): a list of rows, one per (interceptor, scenario).

    Parameters
    ----------
    names : sequence of str
        Synthetic scenarios (:data:`interception.simulation.scenarios.SCENARIOS`).
    tracks : sequence of path, optional
        Recorded files (ETH/UCY obsmat); :func:`recordings` by default.
    interceptor_names : sequence of str
        :data:`interception.interceptors.NAMES`.
    seeds : int
        Seeded runs per synthetic scenario, >= 1.
    min_duration : float
        Only people whose tracks last this long or more, s.
    perfect : bool
        The true state instead of the camera + EKF.
    processes : int
        Worker processes (the batch engine's and the MPC's episodes, the oracles).
    plots : path, optional
        Write one figure per scenario here: the paths of all interceptors
        (seed 0; a file's first person) and the oracle's.
    model : str
        The sensing's model of the person's motion (``EstimationConfig.model``:
        cv, ct, imm), whose turn rate the interceptors that take it predict with;
        the oracle knows the person's path; None: the scenarios'.
    record : bool
        Read the recorded people's oracles from :mod:`interception.comparison.oracle_record`
        where it holds them; False: solve every one.

    Returns
    -------
    list of dict
    """
    if int(seeds) != seeds or seeds < 1:
        raise ValueError(f"seeds must be a whole number >= 1, got {seeds!r}")
    for n in interceptor_names:
        interceptors.get(n)
    synthetic = [scenarios.get(n) for n in names]
    tracks = recordings() if tracks is None else [pedestrians.resolve(t) for t in tracks]
    groups = []  # (label, [(scenario, keep_path)], bound, oracle_rate, oracle results)
    for s in synthetic:
        result = oracle.solve(s)
        bound = result.time_s if result.certified else None
        groups.append((s.name, [(s.replace(seed=k), k == 0) for k in range(int(seeds))], bound, None, [result],
                       None))
    for path in tracks:
        pedestrians.load(path)  # a bad file fails here
        ids = pedestrians.people(path, min_duration)
        people = [scenarios.recorded(path, p, seed=p, min_duration=min_duration) for p in ids]
        results = oracles(people, processes, record)
        if plots is not None and results and not results[0].controls:  # the record keeps no path
            results[0] = oracle.solve(people[0])
        rate = sum(r.reached for r in results) / len(results) if results else None
        groups.append((path.name, [(s, i == 0) for i, s in enumerate(people)], None, rate, results,
                       [r.time_s if r.reached else None for r in results]))
    rows, paths = [], {}
    for name in interceptor_names:
        for label, tasks, bound, rate, _, bounds in groups:
            if not tasks:
                continue
            if model is not None:
                tasks = [(s.replace(estimation=s.estimation.replace(model=model)), keep) for s, keep in tasks]
            runs = _run(name, tasks, perfect, processes)
            rows.append(_row(name, label, runs, bound, rate, bounds))
            paths[(name, label)] = runs[0].get("path")
    if plots is not None:
        for label, tasks, _, _, results, _ in groups:
            if tasks:
                _plot(pathlib.Path(plots), label, tasks[0][0], {n: paths.get((n, label)) for n in interceptor_names},
                      results[0])
    return rows


def figure_paths(scenario, paths, result):
    """The paths of the interceptors (``{name: (M, 2) array or None}``) and of the
    oracle (an :class:`~interception.comparison.oracle.OracleResult`) with the person's, on one figure."""
    from interception.plotting import plt

    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    longest = max((len(xy) for xy in paths.values() if xy is not None), default=0) * scenario.controller.T
    positions, _ = scenario.walker.states(np.arange(0, min(scenario.duration, longest + 1.0), 0.1))
    ax.plot(*positions.T, color="0.6", lw=1, ls="--", label="person")
    ax.plot(*positions[0], marker="o", color="0.6", ms=4)
    for name, xy in paths.items():
        if xy is not None:
            ax.plot(*np.asarray(xy).T, lw=1.2, label=name)
    if result is not None and result.found:
        ax.plot(*oracle.path(result)[:, :2].T, color="k", lw=2, label=f"oracle ({result.time_s:.2f} s)")
        ax.plot(*scenario.walker.state(result.time_s)[0], marker="x", color="k", ms=6)
    ax.plot(*scenario.robot_start[:2], "ko", ms=4)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{scenario.name}: paths (seed {scenario.seed})")
    ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return fig


def _plot(directory, label, scenario, paths, result):
    from interception.plotting import plt

    directory.mkdir(parents=True, exist_ok=True)
    fig = figure_paths(scenario, paths, result)
    out = directory / f"compare_{label.replace('#', '_').replace('.obsmat.txt', '')}.png"
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def _f(x, digits, ci=None):
    if x is None:
        return "-"
    return f"{x:.{digits}f}" + ("" if ci is None else f" ± {ci:.{digits}f}")


def text(rows, markdown=False, notes=True):
    """The comparison as one table per scenario (aligned text or Markdown),
    with the notes on what the columns mean and the MPC's solve times."""
    head = ["interceptor", "success", "arrival [s]", "/ oracle", "angle error [deg]", "closest [m]",
            "∫ω² [rad²/s]", "path [m]"]
    lines = []
    for label in dict.fromkeys(r["scenario"] for r in rows):
        part = [r for r in rows if r["scenario"] == label]
        first = part[0]
        title = f"{label}: {first['episodes']} episodes"
        if first["bound_time_s"] is not None:
            title += f"; oracle {first['bound_time_s']:.2f} s"
        if first["oracle_success_rate"] is not None:
            title += f"; oracle reaches {100 * first['oracle_success_rate']:.0f} %"
        body = []
        for r in part:
            low, high = r["success_rate_ci95"]
            # a row over fewer (or more) episodes than the table's title says it
            name = r["interceptor"] + ("" if r["episodes"] == first["episodes"] else f" ({r['episodes']} episodes)")
            body.append([name, f"{100 * r['success_rate']:.0f} % ({100 * low:.0f}-{100 * high:.0f})",
                         _f(r["arrival_time_s"], 2, r["arrival_time_ci95_s"]), _f(r["arrival_ratio_to_bound"], 2),
                         _f(r["approach_angle_error_deg"], 1, r["approach_angle_error_ci95_deg"]),
                         _f(r["min_distance_m"], 2), _f(r["control_effort"]["omega_squared_rad2_per_s"], 2),
                         _f(r["control_effort"]["path_length_m"], 1)])
        if markdown:
            lines += [f"**{title}**", "", "| " + " | ".join(head) + " |", "|" + "|".join("---" for _ in head) + "|"]
            lines += ["| " + " | ".join(b) + " |" for b in body]
        else:
            widths = [max(len(x) for x in col) for col in zip(head, *body)]
            lines += [title] + ["  " + "  ".join(x.ljust(w) for x, w in zip(b, widths)).rstrip() for b in [head, *body]]
        lines.append("")
    if not notes:
        return "\n".join(lines).rstrip()
    lines.append("success: share intercepted (95 % Wilson interval); arrival and angle error: mean ± 95 % interval "
                 "over the arrivals (angle error: its absolute value); / oracle: mean arrival over the oracle's minimum "
                 "arrival time (per person for a recorded file; below 1 for an arrival away from the exact head-on pose); "
                 "∫ω² and path: "
                 "means per episode. The oracle's rate counts the people it reaches before their track ends: "
                 "a person it finds no solution for may still be reachable (a local solver's failure is no proof).")
    for r in rows:
        if "solve_time_s" in r:
            t = r["solve_time_s"]
            lines.append(f"{r['interceptor']} on {r['scenario']}: {t['solves']} solves, median "
                         f"{1e3 * t['median']:.1f} ms, p95 {1e3 * t['p95']:.1f} ms, p99 {1e3 * t['p99']:.1f} ms, "
                         f"max {1e3 * t['max']:.1f} ms "
                         f"(period {1e3 * t['period']:.0f} ms); {t['fallbacks']} fallbacks to stop-and-face")
    return "\n".join(lines)
