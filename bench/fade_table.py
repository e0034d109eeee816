"""Table I and the recorded people for the sensing's models, horizons and a fading turn.

Usage: python bench/fade_table.py [--seeds N] [--first SEED] [--processes N] [--rows NAME[@RATE],...] [--json FILE]

For each row (a sensing model, the horizon mode, the fade rate of the predicted turn,
``ControllerConfig.turn_fade``): Table I's four walkers with the camera and the filter
(seeds 0 .. N-1, as ``interception table``, or from ``--first``) and every person of both shipped recordings
with a track of 12 s or more (seed = person id, as ``interception pedestrians``).
Prints the mean |approach-angle error| over the arrived runs, the success rate and the
mean arrival time over the minimum-time oracle's (``oracle.solve``, cached) per walker,
the people intercepted per recording, and over every run and person the closest
true distance while the robot moves towards them and the time it drove on a track the
camera did not see.
"""

import argparse
import json

import numpy as np

from interception.comparison import experiments, oracle
from interception.people import pedestrians
from interception.simulation import scenarios

#: name: (sensing model, horizon mode, turn_fade 1/s); the default controller is "cv-continuous"
ROWS = {
    "cv": ("cv", "time-to-go", 0.0),
    "cv-continuous": ("cv", "continuous", 0.0),
    "imm": ("imm", "time-to-go", 0.0),
    "imm-continuous": ("imm", "continuous", 0.0),
    "imm-fade": ("imm", "time-to-go", 0.5),
    "imm-fade-continuous": ("imm", "continuous", 0.5),
    # the IMM of three models: the straight walker, the turning walker and the steady turn
    "imm3-fade-continuous": ("imm3", "continuous", 0.5),
}
MIN_DURATION = 12.0


def task(scenario, model, horizon, fade, **controller):
    """The episode task of ``scenario`` with the sensing ``model``, the horizon, the fade
    rate and any other controller settings."""
    scenario = scenario.replace(estimation=scenario.estimation.replace(model=model))
    return scenario, scenario.controller.replace(horizon_mode=horizon, turn_fade=fade, **controller), False


def tasks(model, horizon, fade, seeds, first=0):
    """(group, task) of every episode of one row."""
    out = []

    def add(group, scenario):
        out.append((group, task(scenario, model, horizon, fade)))

    for walker in scenarios.TABLE_I:
        for seed in range(first, first + seeds):
            add(walker, scenarios.get(walker).replace(seed=seed))
    for name in pedestrians.RECORDINGS:
        for p in pedestrians.people(name, MIN_DURATION):
            add(name, scenarios.recorded(name, p, seed=p, min_duration=MIN_DURATION))
    return out


def row_settings(row):
    """ROWS[row], or for "NAME@RATE" ROWS[NAME] with the fade rate RATE (1/s)."""
    name, _, rate = row.partition("@")
    model, horizon, fade = ROWS[name]
    return model, horizon, float(rate) if rate else fade


def measure(row, seeds, processes, first=0):
    labelled = tasks(*row_settings(row), seeds, first)
    results = experiments.run_tasks([t for _, t in labelled], processes, row, progress=False)
    return summarize(labelled, results)


def summarize(labelled, results, outcomes=False):
    """The summary of one row's runs: per group (of ``labelled``'s (group, task), in the order of
    ``results``) the runs, those intercepted, the mean |approach-angle error| over the arrived ones
    (with ``outcomes`` each run's intercepted too) and, for a group of a Table I walker (its name,
    or its name, a space and a suffix), the mean arrival over the oracle's; over every run the
    closest true distance while the robot moves towards the person and the longest blind driving."""
    groups = {}
    for (group, _), r in zip(labelled, results):
        groups.setdefault(group, []).append(r)
    summary = {}
    for group, runs in groups.items():
        arrived = [abs(r["approach_angle_error_deg"]) for r in runs
                   if r["arrived"] and r["approach_angle_error_deg"] is not None]
        summary[group] = {"runs": len(runs), "intercepted": sum(bool(r["intercepted"]) for r in runs),
                          "angle_error_deg": float(np.mean(arrived)) if arrived else None}
        if outcomes:
            summary[group]["outcomes"] = [bool(r["intercepted"]) for r in runs]
        walker = group.split(" ")[0]
        if walker in scenarios.TABLE_I:
            summary[group]["arrival_over_oracle"] = over_oracle(walker, runs)
    moving = [r["min_distance_robot_moving_m"] for r in results if r["min_distance_robot_moving_m"] is not None]
    summary["closest_moving_m"] = float(min(moving))
    summary["blind_driving_s"] = float(max(r["blind_driving_s"] for r in results))
    return summary


def over_oracle(walker, runs):
    """The mean arrival time over the oracle's minimum for ``walker`` (None without a certified oracle)."""
    bound = oracle.solve(scenarios.get(walker))
    times = [r["arrival_time_s"] for r in runs if r["arrived"]]
    return float(np.mean(times) / bound.time_s) if bound.certified and times else None


def text(row, s):
    cells = []
    for walker in scenarios.TABLE_I:
        g = s[walker]
        angle = "-" if g["angle_error_deg"] is None else f"{g['angle_error_deg']:.1f} deg"
        ratio = "" if g["arrival_over_oracle"] is None else f", {g['arrival_over_oracle']:.2f}"
        cells.append(f"{angle}, {100 * g['intercepted'] / g['runs']:.0f} %{ratio}")
    cells += [f"{s[n]['intercepted']} / {s[n]['runs']}" for n in pedestrians.RECORDINGS]
    cells.append(f"{s['closest_moving_m']:.2f} m")
    return f"| {row} | " + " | ".join(cells) + " |"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first", type=int, default=0, help="the first seed of Table I's walkers")
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--rows", default=",".join(ROWS),
                        help="comma-separated names of ROWS, each optionally NAME@RATE: another fade rate, 1/s")
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    out = {}
    print("| row | " + " | ".join([*scenarios.TABLE_I, *pedestrians.RECORDINGS, "closest while moving"]) + " |",
          flush=True)
    for row in args.rows.split(","):
        out[row] = measure(row, args.seeds, args.processes, args.first)
        print(text(row, out[row]), f"(blind driving {out[row]['blind_driving_s']:.2f} s)", flush=True)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
