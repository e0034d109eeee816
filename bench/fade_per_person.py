"""How much a fade rate chosen per person could gain: the hindsight bound.

Usage: python bench/fade_per_person.py [--seeds N] [--processes N] [--rates R,...] [--horizon H] [--json FILE]

Runs the rows of ``bench/fade_table.py`` with the IMM and a fading turn at each fade
rate of ``--rates`` (``ControllerConfig.turn_fade``, 1/s) on the same episodes: Table I's
four walkers with the camera (seeds 0 .. N-1) and every person of both shipped
recordings with a track of 12 s or more. Then, per episode, the rate that did best in
hindsight (intercepted, then the smallest |approach-angle error|): no estimate of a
person's fade rate, however learnt (an IMM mode, a state), can choose better among these
rates than the one that knew the outcome. Prints, per walker and recording, the fixed
rate's figures beside the bound, and how often each rate was the best.
"""

import argparse
import json
import time

import numpy as np

import fade_table
from interception.comparison import experiments
from interception.people import pedestrians
from interception.simulation import scenarios

GROUPS = (*scenarios.TABLE_I, *pedestrians.RECORDINGS)


def run_rate(rate, horizon, seeds, processes):
    """(group, result) of every episode with the IMM, ``horizon`` and the fade rate ``rate``."""
    labelled = fade_table.tasks("imm", horizon, rate, seeds)
    results = experiments.run_tasks([t for _, t in labelled], processes, f"fade {rate:g}", progress=False)
    return [(group, r) for (group, _), r in zip(labelled, results)]


def score(r):
    """Smaller is better: not intercepted last, then the |approach-angle error|."""
    angle = r["approach_angle_error_deg"]
    return (not r["intercepted"], abs(angle) if angle is not None else np.inf)


def figures(runs):
    arrived = [abs(r["approach_angle_error_deg"]) for r in runs
               if r["arrived"] and r["approach_angle_error_deg"] is not None]
    return {"runs": len(runs), "intercepted": sum(bool(r["intercepted"]) for r in runs),
            "angle_error_deg": float(np.mean(arrived)) if arrived else None}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--rates", default="0,0.2,0.5,1,2")
    parser.add_argument("--fixed", type=float, default=0.5, help="the fixed rate compared with the bound")
    parser.add_argument("--horizon", default="continuous", choices=("continuous", "time-to-go"))
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    rates = [float(r) for r in args.rates.split(",")]
    if args.fixed not in rates:
        rates.append(args.fixed)
    by_rate = {}
    for rate in rates:
        start = time.perf_counter()
        by_rate[rate] = run_rate(rate, args.horizon, args.seeds, args.processes)
        print(f"fade {rate:g} 1/s: {len(by_rate[rate])} episodes in {time.perf_counter() - start:.0f} s", flush=True)
    n = len(by_rate[rates[0]])
    best, wins = [], {rate: 0 for rate in rates}
    for i in range(n):
        group = by_rate[rates[0]][i][0]
        # ties go to the fixed rate, then to the first rate listed
        order = [args.fixed] + [r for r in rates if r != args.fixed]
        choice = min(order, key=lambda rate: score(by_rate[rate][i][1]))
        wins[choice] += 1
        best.append((group, by_rate[choice][i][1]))
    out = {"rates": rates, "fixed": args.fixed, "horizon": args.horizon, "wins": {f"{k:g}": v for k, v in wins.items()},
           "groups": {}}
    print(f"| {args.horizon} | " + " | ".join(GROUPS) + " |")
    for label, runs in [(f"fixed {args.fixed:g} 1/s", by_rate[args.fixed]), ("best per episode", best),
                        *[(f"fixed {r:g} 1/s", by_rate[r]) for r in rates if r != args.fixed]]:
        cells = []
        for g in GROUPS:
            f = figures([r for group, r in runs if group == g])
            out["groups"].setdefault(label, {})[g] = f
            angle = "-" if f["angle_error_deg"] is None else f"{f['angle_error_deg']:.1f} deg"
            cells.append(f"{angle}, {f['intercepted']} / {f['runs']}")
        moving = [r["min_distance_robot_moving_m"] for _, r in runs if r["min_distance_robot_moving_m"] is not None]
        out["groups"][label]["closest_moving_m"] = min(moving)
        print(f"| {label} | " + " | ".join(cells) + f" | closest while moving {min(moving):.2f} m")
    print("best rate per episode:", ", ".join(f"{k:g} 1/s {v}" for k, v in wins.items()))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
