"""The motion limits with the camera + EKF: the recordings and Table I, limited and not.

Usage: python bench/motion_limits.py [--seeds N] [--processes N] [--json FILE] [--stop-margin M]

Runs ETH hotel and UCY zara01 (every person with a track of 12 s or more, seed =
person id) and Table I with prediction (seeds 0 .. N-1, 20 by default) with the
scenarios' controller (the default, no limits) and with the base's limits
(``scenarios.ROBOT_LIMITS``, no reversing), and prints for each: the success, the
closest true distance while the robot drives towards a person (over every recorded
person: ``min_distance_robot_moving_m``) and who sets it, and the people or seeds
that come inside d_stop while the robot drives.
"""

import argparse
import json

from interception.comparison import experiments
from interception.people import pedestrians
from interception.simulation import scenarios

RECORDINGS = ("eth_hotel", "ucy_zara01")
LIMITS = dict(scenarios.ROBOT_LIMITS, allow_reverse=False)


def _summary(tasks, results, keys):
    moving = [(r["min_distance_robot_moving_m"], k) for r, k in zip(results, keys)
              if r["min_distance_robot_moving_m"] is not None]
    closest, who = min(moving) if moving else (None, None)
    d_stop = tasks[0][1].d_stop
    return {"success": sum(bool(r["intercepted"]) for r in results), "episodes": len(results),
            "closest_moving_m": closest, "closest_by": who,
            "inside_d_stop": sorted(k for d, k in moving if d < d_stop)}


def recording(name, limits, perfect, processes, stop_margin=None):
    ids = pedestrians.people(name, 12.0)
    tasks = []
    for p in ids:
        s = scenarios.recorded(name, p, seed=p, min_duration=12.0)
        c = s.controller.replace(**limits) if limits else s.controller
        if stop_margin is not None:
            c = c.replace(stop_margin=stop_margin)
        tasks.append((s, c, perfect))
    return _summary(tasks, experiments.run_tasks(tasks, processes, name, False), ids)


def table(seeds, limits, perfect, processes, stop_margin=None):
    out, all_tasks, all_results, all_keys = {}, [], [], []
    for walker in scenarios.TABLE_I:
        s = scenarios.get(walker)
        c = s.controller.replace(predict=True, **(limits or {}))
        if stop_margin is not None:
            c = c.replace(stop_margin=stop_margin)
        tasks = [(s.replace(seed=k), c, perfect) for k in range(seeds)]
        results = experiments.run_tasks(tasks, processes, walker, False)
        out[walker] = sum(bool(r["intercepted"]) for r in results) / seeds
        all_tasks += tasks
        all_results += results
        all_keys += [f"{walker}/{k}" for k in range(seeds)]
    return {"success_rate": out, **_summary(all_tasks, all_results, all_keys)}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--perfect-sensing", action="store_true")
    ap.add_argument("--stop-margin", type=float)
    ap.add_argument("--only", choices=("limited", "unlimited"))
    ap.add_argument("--json", metavar="FILE")
    args = ap.parse_args(argv)
    report = {}
    for label, limits in (("unlimited", None), ("limited", LIMITS)):
        if args.only and label != args.only:
            continue
        row = {name: recording(name, limits, args.perfect_sensing, args.processes, args.stop_margin)
               for name in RECORDINGS}
        row["table_i"] = table(args.seeds, limits, args.perfect_sensing, args.processes, args.stop_margin)
        report[label] = row
        print(label, json.dumps(row), flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)


if __name__ == "__main__":
    main()
