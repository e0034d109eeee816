"""How often and how far the commanded turn rate jerks from one control step to the next.

Usage: python bench/fade_spikes.py [--seeds N] [--processes N] [--rows NAME[@RATE],...] [--json FILE]

For each row of ``bench/fade_table.py`` (a sensing model, the horizon, the fade rate of the
predicted turn): the circle and sine-high walkers with the camera and the filter (seeds
0 .. N-1) and every person of both shipped recordings with a track of 12 s or more, on the
batch engine (equal to ``simulate``). Over the steps of the approach (both steps in mode
"approach" on a confirmed track, up to the arrival): |d omega|, the change of the
commanded turn rate between consecutive steps, rad/s per 0.02 s step; a spike, a change
followed by one of the opposite sign, of height the smaller of the two; and the largest
change of the goal in F_W between the steps (as ``max_goal_step_m``); over the whole
approach and over its last second (the arrival). Prints per row and group the 99th
percentile and the largest |d omega|, the spikes over 0.5 rad/s (per 100 steps) and the
largest, and the largest goal step.
"""

import argparse
import json

import numpy as np

import fade_table
from interception.batch import batch
from interception.control import policy
from interception.parallel import parallel_map
from interception.simulation import metrics

GROUPS = ("circle", "sine-high", "eth_hotel", "ucy_zara01")
#: A spike counted, rad/s (a tenth of the turn-rate range 2 omega_max = 3 rad/s, per 0.02 s).
SPIKE = 0.5


def command_steps(episode, last=None):
    """(|d omega| over the approach's step pairs, spike heights, the largest goal step over them, m)
    of an episode (the goal steps over every confirmed pair up to the arrival: ``max_goal_step_m``);
    with ``last`` (s), only over the last seconds before the arrival (nothing if it did not arrive)."""
    k = len(episode.t) if episode.arrival_index is None else episode.arrival_index
    omega = episode.command[:k, 1]
    approach = (episode.mode[:k] == policy.MODES[policy.APPROACH]) & (episode.track[:k, 1] > 0.5)
    if last is not None:
        approach &= episode.arrival_index is not None and episode.t[:k] >= episode.t[k] - last
    pairs = approach[1:] & approach[:-1]
    d = np.diff(omega)
    triples = pairs[1:] & pairs[:-1] & (d[1:] * d[:-1] < 0)
    spikes = np.minimum(np.abs(d[1:]), np.abs(d[:-1]))[triples]
    goal = np.hypot(*np.diff(metrics.goal_world(episode)[:k], axis=0).T)[pairs]
    return np.abs(d[pairs]), spikes, float(goal.max()) if goal.size else None


#: The arrival, s: the last second before the stop.
ARRIVAL = 1.0


def _episodes(tasks):
    return [(command_steps(e), command_steps(e, ARRIVAL)) for e in batch.run_batch(tasks, rows=True)]


def measure(row, seeds, processes):
    labelled = [(g, t) for g, t in fade_table.tasks(*fade_table.row_settings(row), seeds) if g in GROUPS]
    tasks = [batch.Task(*t) for _, t in labelled]
    grouped, order = batch._batches(tasks)
    for (key, chunks), members in grouped:  # build once, before the workers start
        batch.rollout(key, chunks, len(members), True)
    parts = parallel_map(_episodes, [[tasks[i] for i in m] for _, m in grouped], processes, False, row,
                         weight=len, here=True)
    results = [None] * len(tasks)
    for i, r in zip(order, (r for part in parts for r in part)):
        results[i] = r
    summary = {}
    for group in GROUPS:
        runs = [r for (g, _), r in zip(labelled, results) if g == group]
        summary[group] = {"runs": len(runs), "approach": _figures([r[0] for r in runs]),
                          "arrival": _figures([r[1] for r in runs])}
    return summary


def _figures(runs):
    d = np.concatenate([r[0] for r in runs])
    spikes = np.concatenate([r[1] for r in runs])
    goal = [r[2] for r in runs if r[2] is not None]
    return {"steps": int(d.size), "d_omega_p99": float(np.percentile(d, 99)), "d_omega_max": float(d.max()),
            "spikes_per_100_steps": float(100 * np.sum(spikes > SPIKE) / d.size),
            "spike_max": float(spikes.max()) if spikes.size else 0.0, "max_goal_step_m": float(max(goal))}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--rows", default="cv-continuous,imm-continuous,imm-fade-continuous",
                        help="comma-separated names of fade_table.ROWS, each optionally NAME@RATE")
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    out = {}
    print("| row | group | steps | d omega p99, max (rad/s) | spikes > 0.5 rad/s per 100 steps, largest (rad/s) "
          "| largest goal step (m) |")
    print("| --- | --- | --- | --- | --- | --- |")
    for row in args.rows.split(","):
        out[row] = measure(row, args.seeds, args.processes)
        for group, figures in out[row].items():
            for part in ("approach", "arrival"):
                s = figures[part]
                print(f"| {row} | {group} {part} | {s['steps']} | {s['d_omega_p99']:.2f}, {s['d_omega_max']:.2f} | "
                      f"{s['spikes_per_100_steps']:.2f}, {s['spike_max']:.2f} | {s['max_goal_step_m']:.3f} |",
                      flush=True)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
