"""Where the IMM's approach-angle error on a turning walker comes from: the turn rate or the state.

Usage: python bench/turn_rate_diagnosis.py [--walker NAME] [--model imm|imm3] [--seeds N] [--first SEED]
                                           [--fade RATE] [--processes N] [--json FILE]

Runs the readable closed loop (camera + ``TrackedIMM`` of ``--model``, the continuous horizon, the fade
rate ``--fade``, ``ControllerConfig.turn_fade``) on Table I's walker ``--walker`` over
seeds ``first .. first + N - 1``, six times on the same camera noise, the policy given:

* ``estimated``: the IMM's estimate and turn rate, as it runs;
* ``true turn rate``: the walker's true turn rate instead of the IMM's (the filter,
  the camera and the estimated position and velocity unchanged);
* ``true velocity``: the true velocity of the person in F_R (eq. 5) instead of the estimate's;
* ``true velocity and turn rate``: both;
* ``true state``: the true relative position and velocity (eqs. 3, 5);
* ``true state and turn rate``: all of them.

Prints each one's mean |approach-angle error| and success, then the turn rate over the
episodes as it runs (``estimated``): the truth, the combined estimate's, the turning
model's, the turning model's probability and the rate the policy predicts with
(``TrackedIMM.omega_t``), their means (and spread over the seeds) at fixed times before
the arrival, the last seconds in which the goal is fixed.
"""

import argparse
import json

import numpy as np

from interception import generated as G
from interception.parallel import parallel_map
from interception.simulation import scenarios, simulation
from interception.simulation.sensing import CameraEKF

MODES = ("estimated", "true turn rate", "true velocity", "true velocity and turn rate", "true state",
         "true state and turn rate")
#: Seconds before the arrival at which the turn rate is reported.
BEFORE_ARRIVAL = (3.0, 2.0, 1.0, 0.5, 0.0)


def true_turn_rate(walker, t, dt=1e-4):
    """The walker's turn rate at t, rad/s: (v x a) / |v|^2 by central differences."""
    (_, v0), (_, v1) = walker.state(t - dt), walker.state(t + dt)
    v, a = (v0 + v1) / 2, (v1 - v0) / (2 * dt)
    speed2 = float(v @ v)
    return float(v[0] * a[1] - v[1] * a[0]) / speed2 if speed2 > 1e-12 else 0.0


class _Diagnosed(CameraEKF):
    """The camera and the IMM, logging the turn rate and optionally handing the policy the truth."""

    def __init__(self, config, seed, walker, mode):
        self.walker, self.mode = walker, mode
        super().__init__(config, seed=seed)

    def reset(self, seed=None):
        super().reset(seed)
        self.log, self._t = [], 0.0

    def estimate(self, t, pose, person_position, person_velocity, command, T):
        out = super().estimate(t, pose, person_position, person_velocity, command, T)
        self._t = t
        i = self.ekf.imm
        if i.initialised and i._imm is not None:
            self.log.append((t, true_turn_rate(self.walker, t), float(i.x[4]), float(i.filters[1].x[4, 0]),
                             float(i.mu[1]), float(self.ekf.omega_t)))
        if out is not None and ("velocity" in self.mode or "state" in self.mode):
            true = tuple(float(o) for o in G.relative_state(*pose, *person_position, *person_velocity))
            out = true if "state" in self.mode else (*out[:2], *true[2:])
        return out

    def track(self):
        track = super().track()
        if "turn rate" in self.mode and self.ekf.has_track:
            track["omega_t"] = true_turn_rate(self.walker, self._t)
        return track


def run(item):
    walker_name, seed, fade, mode, model = item
    scenario = scenarios.get(walker_name).replace(seed=seed)
    scenario = scenario.replace(estimation=scenario.estimation.replace(model=model))
    config = scenario.controller.replace(horizon_mode="continuous", turn_fade=fade)
    sensing = _Diagnosed(scenario.estimation, seed, scenario.walker, mode)
    episode = simulation.simulate(scenario, config, sensing)
    m = episode.metrics
    arrival = None if episode.arrival_index is None else episode.arrival_index * config.T
    return {"seed": seed, "mode": mode, "intercepted": m["intercepted"], "arrived": m["arrived"],
            "angle_deg": m["approach_angle_error_deg"], "arrival_s": arrival, "log": sensing.log}


def summary(results):
    out = {}
    for mode in MODES:
        runs = [r for r in results if r["mode"] == mode]
        angles = [abs(r["angle_deg"]) for r in runs if r["arrived"] and r["angle_deg"] is not None]
        out[mode] = {"angle_deg": float(np.mean(angles)) if angles else None,
                     "success": float(np.mean([r["intercepted"] for r in runs]))}
    runs = [r for r in results if r["mode"] == "estimated" and r["arrival_s"] is not None]
    rates = {}
    for before in BEFORE_ARRIVAL:
        rows = []
        for r in runs:
            log = np.array(r["log"])
            rows.append(log[np.argmin(abs(log[:, 0] - (r["arrival_s"] - before)))])
        rows = np.array(rows)
        rates[before] = {name: (float(rows[:, k].mean()), float(rows[:, k].std()))
                         for k, name in enumerate(("t", "true", "combined", "turning", "mu_turning", "policy"))}
    out["turn_rate_before_arrival"] = rates
    return out


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--walker", default="circle", choices=scenarios.TABLE_I)
    parser.add_argument("--model", default="imm", choices=("imm", "imm3"), help="the IMM's models")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--fade", type=float, default=0.5, help="ControllerConfig.turn_fade, 1/s")
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    items = [(args.walker, s, args.fade, m, args.model) for m in MODES for s in range(args.first, args.first + args.seeds)]
    s = summary(parallel_map(run, items, processes=args.processes, progress=True, label=args.walker))
    print(f"{args.walker}, {args.model}, fade {args.fade:g} 1/s, seeds {args.first}-{args.first + args.seeds - 1}")
    print("| policy given | mean angle error | success |\n|---|---|---|")
    for mode in MODES:
        angle = "-" if s[mode]["angle_deg"] is None else f"{s[mode]['angle_deg']:.1f} deg"
        print(f"| {mode} | {angle} | {100 * s[mode]['success']:.0f} % |")
    print("\n| before arrival | true | combined | turning model's | P(turning) | policy's |\n|---|---|---|---|---|---|")
    for before, r in s["turn_rate_before_arrival"].items():
        cells = [f"{r[k][0]:+.3f} ({r[k][1]:.3f})" for k in ("true", "combined", "turning")]
        cells += [f"{r['mu_turning'][0]:.2f}", f"{r['policy'][0]:+.3f} ({r['policy'][1]:.3f})"]
        print(f"| {before:.1f} s | " + " | ".join(cells) + " |")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(s, f, indent=1)


if __name__ == "__main__":
    main()
