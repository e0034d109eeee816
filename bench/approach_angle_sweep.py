"""Interception over approach angles, walking speeds and start poses, drawn at random.

Usage: python bench/approach_angle_sweep.py [--camera] [--draws N] [--seed S] [--speeds LOW,HIGH]

Each draw: a person 5-10 m from the robot at any bearing, walking straight at a speed
in [LOW, HIGH] m/s (default 0.4-0.6) in any direction, the robot facing any way, beta
anywhere in [-pi, pi]; perfect sensing, or the camera and the EKF (seed = draw). Prints
how many were intercepted and arrived, the smallest true distance while the robot
closed on the person, and the draws that were not intercepted.
"""

import argparse

import numpy as np

from interception.batch import batch
from interception.control.controller import ControllerConfig
from interception.people.walkers import StraightWalker
from interception.simulation.scenarios import Scenario


def draws(n, seed, speeds):
    """(parameters, scenario) of each draw."""
    rng = np.random.default_rng(seed)
    for i in range(n):
        speed, beta = rng.uniform(*speeds), rng.uniform(-np.pi, np.pi)
        distance, bearing, heading, facing = (rng.uniform(5, 10), rng.uniform(-np.pi, np.pi),
                                              rng.uniform(-np.pi, np.pi), rng.uniform(-np.pi, np.pi))
        start = distance * np.array([np.cos(bearing), np.sin(bearing)])
        walker = StraightWalker(start=tuple(start), heading=heading, speed=speed)
        yield ((speed, beta, distance, bearing, heading, facing),
               Scenario("draw", "", (0.0, 0.0, facing), walker, ControllerConfig(beta=beta), duration=60.0, seed=i))


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--camera", action="store_true", help="the camera and the EKF instead of perfect sensing")
    parser.add_argument("--draws", type=int, default=400)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--speeds", default="0.4,0.6", help="LOW,HIGH walking speeds, m/s")
    args = parser.parse_args()
    speeds = tuple(float(v) for v in args.speeds.split(","))
    drawn = list(draws(args.draws, args.seed, speeds))
    results = batch.run([(s, s.controller, not args.camera) for _, s in drawn], processes=batch.cpu_count())
    closest = [r["min_distance_robot_moving_m"] for r in results if r["min_distance_robot_moving_m"] is not None]
    print(f"intercepted {sum(r['intercepted'] for r in results)}/{len(results)}, "
          f"arrived {sum(r['arrived'] for r in results)}, closest while closing {min(closest):.3f} m")
    for (speed, beta, distance, bearing, heading, facing), r in zip((p for p, _ in drawn), results):
        if not r["intercepted"]:
            print(f"  speed {speed:.2f} beta {beta:+.2f} distance {distance:.1f} bearing {bearing:+.2f} "
                  f"heading {heading:+.2f} facing {facing:+.2f}: {r['failure']}, error {r['approach_angle_error_deg']}")


if __name__ == "__main__":
    main()
