"""The arrival onto the point (``ControllerConfig.sight_radius``) against the heading of eq. (12), side by side.

Usage: python bench/arrival_sight.py [--radii R,...] [--models cv,imm] [--processes N] [--json FILE]

For each sensing model (``cv``: the default controller; ``imm``: the IMM with a fading turn,
``turn_fade`` 0.5 1/s), both with the continuous horizon, and each ``sight_radius`` (m; 0: off,
the heading of eq. 12 up to the arrival): Table I's four walkers with the camera and the
filter, seeds 0-19 and, held out, 20-59; every person of both shipped recordings
with a track of 12 s or more with seed = person id (as ``interception pedestrians``) and,
to see past one draw of the camera's noise, with three more seeds per person (id + 1000,
2000, 3000; their mean). Prints one markdown row per (model, radius): the success per walker,
the people intercepted, the closest true distance while the robot moves towards a person
and the longest driving on a track the camera did not see, over every run.
"""

import argparse
import json

import numpy as np

import fade_table
from interception.comparison import experiments
from interception.people import pedestrians
from interception.simulation import scenarios

OFFSETS = (1000, 2000, 3000)


def tasks(model, fade, radius):
    """(group, task) of every episode of one row."""
    out = []

    def add(group, scenario):
        out.append((group, fade_table.task(scenario, model, "continuous", fade, sight_radius=radius)))

    for walker in scenarios.TABLE_I:
        for seed in range(60):
            add(walker if seed < 20 else f"{walker} 20-59", scenarios.get(walker).replace(seed=seed))
    for name in pedestrians.RECORDINGS:
        for p in pedestrians.people(name, fade_table.MIN_DURATION):
            for offset in (0, *OFFSETS):
                add(name if offset == 0 else f"{name}+", scenarios.recorded(name, p, seed=p + offset,
                                                                           min_duration=fade_table.MIN_DURATION))
    return out


def measure(model, radius, processes):
    fade = 0.5 if model == "imm" else 0.0
    labelled = tasks(model, fade, radius)
    results = experiments.run_tasks([t for _, t in labelled], processes, f"{model} {radius:g}", progress=False)
    groups = {}
    for (group, _), r in zip(labelled, results):
        groups.setdefault(group, []).append(bool(r["intercepted"]))
    moving = [r["min_distance_robot_moving_m"] for r in results if r["min_distance_robot_moving_m"] is not None]
    out = {g: int(sum(v)) for g, v in groups.items()}
    out.update({f"{g}+": float(np.mean(np.reshape(groups[f"{g}+"], (-1, len(OFFSETS))).sum(axis=0)))
                for g in pedestrians.RECORDINGS})
    out["runs"] = {g: len(v) for g, v in groups.items()}
    out["closest_moving_m"] = float(min(moving))
    out["blind_driving_s"] = float(max(r["blind_driving_s"] for r in results))
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--radii", default="0,0.4,0.55,0.8")
    parser.add_argument("--models", default="cv,imm")
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    names = [*scenarios.TABLE_I, *(f"{w} 20-59" for w in scenarios.TABLE_I), *pedestrians.RECORDINGS]
    print("| model | sight_radius | " + " | ".join([*names[:-2],
                                                    *pedestrians.RECORDINGS, "ETH, 3 more seeds",
                                                    "Zara01, 3 more seeds", "closest while moving",
                                                    "blind driving"]) + " |", flush=True)
    out = {}
    for model in args.models.split(","):
        for radius in (float(r) for r in args.radii.split(",")):
            s = out[f"{model}@{radius:g}"] = measure(model, radius, args.processes)
            cells = [f"{s[g]} / {s['runs'][g]}" for g in names]
            cells += [f"{s[g + '+']:.2f}" for g in pedestrians.RECORDINGS]
            cells += [f"{s['closest_moving_m']:.3f} m", f"{s['blind_driving_s']:.2f} s"]
            print(f"| {model} | {radius:g} m | " + " | ".join(cells) + " |", flush=True)
            if args.json:
                with open(args.json, "w") as f:
                    json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
