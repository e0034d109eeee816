"""Going round the person with a camera that does not see all round.

Usage: python bench/narrow_camera.py [--cameras PAN:FOV,...] [--seeds N] [--processes N]

For each camera (pan limit and field of view, deg; pan 0: a fixed camera): the straight
walker at 0.4 and 0.6 m/s met from behind (beta = pi) from four start poses round them,
with the camera and the EKF, camera seeds 0 .. N-1. Prints the camera's view_limit, how
many were intercepted, the time the true bearing was beyond view_limit while the goal was
led round the person (the generated detour's turn non-zero on the estimate the controller
gets), the time the robot stood to re-acquire the person, the time the track was lost,
and the median and largest |approach-angle error|.
"""

import argparse
import math

import numpy as np

from interception import generated as G
from interception.batch import batch
from interception.simulation.camera import CameraConfig, view_limit
from interception.simulation.scenarios import SCENARIOS

STARTS = [(0.0, 0.0, 0.0), (3.0, -2.0, 1.0), (12.0, 2.0, 2.5), (2.0, 9.0, -0.5)]
SPEEDS = (0.4, 0.6)


def tasks(camera, seeds):
    out = []
    for speed in SPEEDS:
        for start in STARTS:
            for seed in range(seeds):
                s = SCENARIOS["straight"].with_speed(speed).replace(robot_start=start, seed=seed)
                s = s.replace(estimation=s.estimation.replace(camera=camera))
                out.append(batch.Task(s, s.controller.replace(beta=np.pi), False))
    return out


def going_round(config, limit, estimate):
    """Whether the detour acts at each step, on the estimate the controller gets."""
    n = len(estimate)
    _, bearing, _, sigma_walk, _ = G.error_coordinates.map(n)(*estimate.T, config.beta)
    w = G.walking_weight.map(n)(estimate[:, 2], estimate[:, 3], config.v_walk_min)
    turn = G.detour_standoff_point.map(n)(estimate[:, 0], estimate[:, 1], sigma_walk, bearing, w,
                                          config.d_stop + config.stop_margin, limit)[3]
    return np.asarray(turn).ravel() != 0


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cameras", default="170:60,60:60,0:120,0:90", help="PAN:FOV pairs, deg")
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--processes", type=int, default=2)
    args = parser.parse_args()
    for pair in args.cameras.split(","):
        pan, fov = (float(q) for q in pair.split(":"))
        camera = CameraConfig(pan_limit=math.radians(pan), fov=math.radians(fov))
        runs = tasks(camera, args.seeds)
        results = batch.run(runs, processes=args.processes)
        episodes = batch.run_batch(runs, rows=True)
        config = runs[0].config
        limit = min(config.view_limit, view_limit(camera, config.omega_max))
        beyond = standing = 0.0
        for episode in episodes:
            end = episode.arrival_index if episode.arrival_index is not None else len(episode.t)
            acts = going_round(config, limit, episode.estimate[:end])
            beyond += np.sum(acts & (np.abs(episode.bearing[:end]) > limit)) * config.T
            standing += np.sum(episode.mode[:end] == "reacquire") * config.T
        errors = [abs(r["approach_angle_error_deg"]) for r in results if r["approach_angle_error_deg"] is not None]
        print(f"pan {pan:g} deg, fov {fov:g} deg (view_limit {math.degrees(limit):.1f} deg): intercepted "
              f"{sum(r['intercepted'] for r in results)}/{len(results)}, arrived {sum(r['arrived'] for r in results)}; "
              f"beyond view_limit going round {beyond:.2f} s, standing to re-acquire {standing:.2f} s, "
              f"track lost {sum(r['track_lost_s'] for r in results):.2f} s; |angle error| median "
              f"{np.median(errors):.1f}, max {max(errors):.1f} deg")


if __name__ == "__main__":
    main()
