"""Arrival over person speeds, approach angles and walking directions.

Usage: python bench/arrival_sweep.py [--camera] [--json FILE]

A person starts 5 m ahead of the robot (which faces them) and walks straight
on at one of six speeds (0 to 0.9 v_max) in one of five directions (0 = straight
away from the robot); the robot arrives from one of nine approach angles beta in
[-pi, pi]: 270 episodes, with perfect sensing or with the camera (seed = index).
Prints how many arrived and were intercepted, the smallest true distance while
the robot closed on the person, and the episodes that did not arrive.
"""

import argparse
import json

import numpy as np

from interception.batch import batch
from interception.control.controller import ControllerConfig
from interception.simulation.scenarios import Scenario
from interception.people.walkers import StraightWalker

SPEEDS = np.linspace(0.0, 0.9, 6)  # in units of v_max
BETAS = np.linspace(-np.pi, np.pi, 9)
DIRECTIONS = np.linspace(0.0, 2 * np.pi, 5, endpoint=False)


def episodes(camera=False, distance=5.0):
    """(label, task) of every episode of the sweep."""
    v_max = ControllerConfig().v_max
    out = []
    for speed in SPEEDS:
        for beta in BETAS:
            for heading in DIRECTIONS:
                u = speed * v_max
                duration = 30.0 + 3.0 * distance / max(v_max - u, 0.1)
                scenario = Scenario("sweep", "", (0.0, 0.0, 0.0),
                                    StraightWalker(start=(distance, 0.0), heading=heading, speed=max(u, 1e-6)),
                                    ControllerConfig(beta=beta), duration=duration, seed=len(out))
                out.append(((round(u, 3), round(beta, 3), round(heading, 3)), (scenario, scenario.controller, not camera)))
    return out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--camera", action="store_true")
    parser.add_argument("--json")
    parser.add_argument("--processes", type=int, default=1)
    args = parser.parse_args(argv)
    runs = episodes(args.camera)
    results = batch.run([task for _, task in runs], processes=args.processes)
    moving = [r["min_distance_robot_moving_m"] for r in results if r["min_distance_robot_moving_m"] is not None]
    missed = [(label, r["failure"]) for (label, _), r in zip(runs, results) if not r["arrived"]]
    summary = {"episodes": len(runs), "arrived": sum(r["arrived"] for r in results),
               "intercepted": sum(r["intercepted"] for r in results),
               "min_distance_robot_moving_m": min(moving) if moving else None,
               "not_arrived": missed}
    print(json.dumps({k: v for k, v in summary.items() if k != "not_arrived"}))
    for label, failure in missed:
        print("  not arrived (speed, beta, heading):", label, failure)
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"summary": summary, "results": [dict(label=label, **r) for (label, _), r in
                                                       zip(runs, results)]}, f, default=str)


if __name__ == "__main__":
    main()
