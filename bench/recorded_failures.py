"""Why recorded people are not intercepted: each failure, what the person does, the oracle's answer.

Usage: python bench/recorded_failures.py [RECORDING] [--row NAME] [--sight-radius R] [--processes N] [--json FILE]

Runs one row of ``bench/fade_table.py`` (``imm-fade-continuous`` by default) on every
person of a recording (a shipped name or an obsmat path) with a track of 12 s or
more (seed = person id), with the camera + filter and with perfect sensing, and
prints one line per person that either run fails: the failure reason of each, what
the person does over the episode (``behaviour``), and whether the minimum-time
oracle reaches them (the shipped record, else solved). Then the counts by cause, and
over every person the robot reached with the camera, the failures among those whose
walking direction changed by more than 15 deg over the ``TURN_WINDOW`` s before the
arrival (a late turn) and among the others. ``--sight-radius``: the controller's
``sight_radius`` (m, the arrival onto the point; 0, the default, off).

The person's behaviour, from the track over the episode's first ``LOOK`` s (the
robot's chance to intercept): ``stops`` (slower than 0.3 m/s for 1 s or more),
``slow`` (mean speed under 0.6 m/s), ``turns`` (the walking direction changes by
more than 60 deg), ``group`` (another person within 1.5 m for half the time or more),
else ``straight``; several may hold.
"""

import argparse
import json

import numpy as np

import fade_table
from interception.comparison import experiments, oracle, oracle_record
from interception.people import pedestrians
from interception.simulation import scenarios

LOOK = 12.0
#: The window before the arrival over which a change of walking direction counts as a late turn, s.
TURN_WINDOW, LATE_TURN = 1.5, np.deg2rad(15.0)
STOP_SPEED, STOP_TIME, SLOW, TURN, GROUP_DISTANCE = 0.3, 1.0, 0.6, np.deg2rad(60), 1.5


def behaviour(path, person, tracks):
    """The labels of the person's motion (module docstring)."""
    tr = tracks[person]
    keep = tr.t - tr.t[0] <= LOOK
    t, xy = tr.t[keep], tr.xy[keep]
    v = np.diff(xy, axis=0) / np.diff(t)[:, None]
    speed = np.hypot(*v.T)
    dt = np.diff(t)
    labels = []
    slow_run, longest = 0.0, 0.0
    for s, h in zip(speed, dt):
        slow_run = slow_run + h if s < STOP_SPEED else 0.0
        longest = max(longest, slow_run)
    if longest >= STOP_TIME:
        labels.append("stops")
    if np.mean(speed) < SLOW:
        labels.append("slow")
    moving = speed > STOP_SPEED
    if moving.sum() >= 2:
        heading = np.unwrap(np.arctan2(v[moving, 1], v[moving, 0]))
        if np.ptp(heading) > TURN:
            labels.append("turns")
    near = 0
    for k, tk in enumerate(t):
        for q, other in tracks.items():
            if q == person or not other.t[0] <= tk <= other.t[-1]:
                continue
            j = np.searchsorted(other.t, tk)
            if j < other.t.size and np.hypot(*(other.xy[j] - xy[k])) < GROUP_DISTANCE:
                near += 1
                break
    if near >= t.size / 2:
        labels.append("group")
    return labels or ["straight"], float(np.mean(speed))


def oracle_reached(scenario):
    result = oracle_record.lookup(scenario) or oracle.solve(scenario)
    return bool(result.reached), result.time_s


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("recording", nargs="?", default="ucy_zara01")
    parser.add_argument("--row", default="imm-fade-continuous", help="a row of bench/fade_table.py, NAME[@RATE]")
    parser.add_argument("--sight-radius", type=float, default=0.0)
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    model, horizon, fade = fade_table.row_settings(args.row)
    path = pedestrians.resolve(args.recording)
    ids = pedestrians.people(path, fade_table.MIN_DURATION)
    runs = {}
    for perfect in (False, True):
        tasks = []
        for p in ids:
            s = scenarios.recorded(path, p, seed=p, min_duration=fade_table.MIN_DURATION)
            s = s.replace(estimation=s.estimation.replace(model=model))
            tasks.append((s, s.controller.replace(horizon_mode=horizon, turn_fade=fade,
                                                  sight_radius=args.sight_radius), perfect))
        runs[perfect] = experiments.run_tasks(tasks, args.processes, f"perfect={perfect}", progress=False)
    frames = _absolute(path)
    rows = []
    for i, p in enumerate(ids):
        camera, perfect = runs[False][i], runs[True][i]
        if camera["intercepted"] and perfect["intercepted"]:
            continue
        s = scenarios.recorded(path, p, seed=p, min_duration=fade_table.MIN_DURATION)
        reached, t_oracle = oracle_reached(s)
        labels, speed = behaviour(path, p, frames)
        rows.append({"person": p, "camera": camera["failure"], "perfect": perfect["failure"],
                     "behaviour": labels, "speed": speed, "oracle": reached, "oracle_time_s": t_oracle,
                     "angle_deg": camera["approach_angle_error_deg"], "arrival_s": camera["arrival_time_s"],
                     "angle_perfect_deg": perfect["approach_angle_error_deg"]})
    print(f"{args.recording}, {args.row}: camera {sum(r['intercepted'] for r in runs[False])}/{len(ids)}, "
          f"perfect {sum(r['intercepted'] for r in runs[True])}/{len(ids)}")
    print("| person | camera | perfect | behaviour | mean speed | angle (camera / perfect) | oracle |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        ang = " / ".join("-" if a is None else f"{a:.0f}" for a in (r["angle_deg"], r["angle_perfect_deg"]))
        otime = "no" if not r["oracle"] else f"{r['oracle_time_s']:.1f} s"
        print(f"| {r['person']} | {r['camera'] or 'ok'} | {r['perfect'] or 'ok'} | {', '.join(r['behaviour'])} | "
              f"{r['speed']:.2f} | {ang} | {otime} |")
    counts = {}
    for r in rows:
        if r["camera"]:
            key = (r["camera"], r["behaviour"][0], "oracle" if r["oracle"] else "no oracle")
            counts[key] = counts.get(key, 0) + 1
    for key, n in sorted(counts.items(), key=lambda kv: -kv[1]):
        print(f"  {n:3d}  {' / '.join(key)}")
    late = {True: [0, 0], False: [0, 0]}  # late turn: [arrived, failed]
    for i, p in enumerate(ids):
        r = runs[False][i]
        if not r["arrived"]:
            continue
        walker = scenarios.recorded(path, p, seed=p, min_duration=fade_table.MIN_DURATION).walker
        _, v = walker.states(np.array([max(r["arrival_time_s"] - TURN_WINDOW, 0.0), r["arrival_time_s"]]))
        turn = abs(np.angle(np.exp(1j * (np.arctan2(v[1, 1], v[1, 0]) - np.arctan2(v[0, 1], v[0, 0])))))
        late[bool(turn > LATE_TURN)][0] += 1
        late[bool(turn > LATE_TURN)][1] += not r["intercepted"]
    for key, label in ((True, "a late turn"), (False, "no late turn")):
        print(f"  arrived after {label} (> 15 deg over the last {TURN_WINDOW:g} s): {late[key][0]}, "
              f"failed {late[key][1]}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "late_turn": {str(k): v for k, v in late.items()}}, f, indent=1)


def _absolute(path):
    """Every person's track with absolute times, ``{id: Track}`` (from the file's frame numbers)."""
    import dataclasses

    period = pedestrians.clock(path).frame_period_s
    rows = pedestrians._rows(pedestrians.resolve(path))
    first = {int(p): rows[rows[:, 1] == p, 0].min() * period for p in np.unique(rows[:, 1])}
    return {p: dataclasses.replace(tr, t=tr.t + first[p]) for p, tr in pedestrians.load(path).items()}


if __name__ == "__main__":
    main()
