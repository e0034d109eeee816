"""The candidates for the default sensing model, side by side: Table I, held-out seeds, both recordings, safety.

Usage: python bench/default_model.py [--rows NAME,...] [--held-out FIRST,LAST] [--draws N] [--processes N] [--json FILE]

For each row (the sensing's model, ``ControllerConfig.turn_fade`` 1/s and
``ControllerConfig.sight_radius`` m; the rest the default controller, continuous horizon):
Table I's four walkers with the camera and the filter over seeds 0-19 (as ``interception
table``) and, held out, seeds 100-119 (``--held-out``); every person of both shipped
recordings with a track of 12 s or more with seed = person id (as ``interception
pedestrians``) and, as more draws of the camera's noise, seed = person id + 1000 (and
+ 2000, ... with ``--draws``). Prints per row the mean
|approach-angle error| over the arrived runs, the success rate and the mean arrival time
over the minimum-time oracle's per walker, the people intercepted per recording, and over
every run and person the closest true distance while the robot moves towards them and the
longest driving on a track the camera did not see.
"""

import argparse
import json
import time


import fade_table
from interception.comparison import experiments
from interception.people import pedestrians
from interception.simulation import scenarios

#: name: (sensing model, turn_fade 1/s, sight_radius m)
ROWS = {
    "cv": ("cv", 0.0, 0.0),
    "cv-sight0.4": ("cv", 0.0, 0.4),
    "imm": ("imm", 0.0, 0.0),
    "imm-sight0.4": ("imm", 0.0, 0.4),
    "imm-fade0.5": ("imm", 0.5, 0.0),
    "imm-fade0.5-sight0.4": ("imm", 0.5, 0.4),
    # other fade rates (1/s)
    "imm-fade0.2": ("imm", 0.2, 0.0),
    "imm-fade1": ("imm", 1.0, 0.0),
}
MIN_DURATION = 12.0
SEEDS = {"": range(0, 20), " 100-119": range(100, 120)}
DRAWS = {"": 0, " +1000": 1000}


def tasks(model, fade, radius):
    """(group, task) of every episode of one row."""
    out = []

    def add(group, scenario):
        out.append((group, fade_table.task(scenario, model, "continuous", fade, sight_radius=radius)))

    for walker in scenarios.TABLE_I:
        for suffix, seeds in SEEDS.items():
            for seed in seeds:
                add(walker + suffix, scenarios.get(walker).replace(seed=seed))
    for name in pedestrians.RECORDINGS:
        for suffix, offset in DRAWS.items():
            for p in pedestrians.people(name, MIN_DURATION):
                add(name + suffix, scenarios.recorded(name, p, seed=p + offset, min_duration=MIN_DURATION))
    return out


def measure(row, processes):
    labelled = tasks(*ROWS[row])
    start = time.perf_counter()
    results = experiments.run_tasks([t for _, t in labelled], processes, row, progress=False)
    wall = time.perf_counter() - start
    summary = fade_table.summarize(labelled, results, outcomes=True)
    summary["closest_m"] = float(min(r["min_distance_m"] for r in results))
    summary["wall_s"] = wall
    summary["episodes"] = len(results)
    return summary


def text(row, s):
    cells = []
    for suffix in SEEDS:
        for walker in scenarios.TABLE_I:
            g = s[walker + suffix]
            angle = "-" if g["angle_error_deg"] is None else f"{g['angle_error_deg']:.1f} deg"
            ratio = "" if g["arrival_over_oracle"] is None else f", {g['arrival_over_oracle']:.2f}"
            cells.append(f"{angle}, {100 * g['intercepted'] / g['runs']:.0f} %{ratio}")
    for suffix in DRAWS:
        cells += [f"{s[n + suffix]['intercepted']} / {s[n + suffix]['runs']}" for n in pedestrians.RECORDINGS]
    cells += [f"{s['closest_moving_m']:.3f} m", f"{s['blind_driving_s']:.2f} s"]
    return f"| {row} | " + " | ".join(cells) + " |"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--rows", default=",".join(list(ROWS)[:6]), help="names of ROWS (default: the first six)")
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--held-out", default="100,119", help="the first and last held-out seed of Table I")
    parser.add_argument("--draws", type=int, default=1, help="draws of the recordings beside seed = person id")
    args = parser.parse_args()
    first, last = (int(x) for x in args.held_out.split(","))
    SEEDS.clear()
    SEEDS.update({"": range(0, 20), f" {first}-{last}": range(first, last + 1)})
    DRAWS.clear()
    DRAWS.update({"": 0, **{f" +{1000 * k}": 1000 * k for k in range(1, args.draws + 1)}})
    heads = [w + s for s in SEEDS for w in scenarios.TABLE_I]
    heads += [n + s for s in DRAWS for n in pedestrians.RECORDINGS]
    print("| row | " + " | ".join([*heads, "closest while moving", "blind driving"]) + " |", flush=True)
    out = {}
    for row in args.rows.split(","):
        out[row] = measure(row, args.processes)
        print(text(row, out[row]), f"({out[row]['episodes']} episodes, {out[row]['wall_s']:.0f} s)", flush=True)
        if args.json:
            with open(args.json, "w") as f:
                json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
