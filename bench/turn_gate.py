"""The turn rate (and state) the policy predicts with, taken from the IMM in other ways than by the model probability.

Usage: python bench/turn_gate.py [--variants NAME,...] [--seeds N] [--first SEED] [--walkers NAME,...]
                                 [--recordings] [--processes N] [--json FILE]

Runs the readable closed loop (camera, the continuous horizon, the fading turn 0.5 1/s) on Table I's
walkers (seeds ``first .. first + N - 1``, and with ``--recordings`` every person of both shipped
recordings with a track of 12 s or more, as ``bench/fade_table.py``) for each variant of what the
sensing hands the policy (the filter itself runs unchanged):

* ``imm``, ``imm3``: as the loop runs (``TrackedIMM.omega_t``: the turning models' rates times
  their probabilities, and the combined estimate);
* ``imm-sig``: the turning model's rate in proportion to how clearly it differs from zero,
  omega_ct min(1, z / 2), z = |omega_ct| / sigma_omega from its own covariance;
* ``imm3-sig``: the same on the steady turn's rate (the turning model's times its probability added);
* ``imm-persist``: the turning model's rate weighted by the persistence of its sign over the last
  3 s (the fraction of the steps in which it had the sign of the moment, 1/2 -> 0, 1 -> 1);
* ``imm3-agree``: the steady turn's rate in proportion to how far the turning model's (which
  follows a changing rate sooner) agrees with it, mu_ct omega_ct + mu_st omega_st clip(omega_ct / omega_st, 0, 1);
* ``imm3-lr@W``: a likelihood ratio of the steady turn against the turning model over the detections
  of the last W seconds (1 by default), r, the sum of the differences of their innovations'
  log-likelihoods; the policy's rate omega_st s + mu_ct omega_ct (1 - s), s = 1 / (1 + exp(-r)): the
  steady turn's rate where it explains the last seconds better, the loop's turning model's share where not;
* ``imm3-st-state``: the policy's velocity and position moved towards the steady turn's by its
  probability (x + mu_st (x_st - x)), the rate as the loop's;
* ``imm3-st-sig-state``: the same by min(1, z_st / 2) in place of the probability, and the rate
  omega_st min(1, z_st / 2).
"""

import argparse
import json

import numpy as np

from interception.estimation.imm import IMMConfig, MODEL_SETS, TrackedIMM
from interception.parallel import parallel_map
from interception.people import pedestrians
from interception.simulation import scenarios, sensing, simulation

FADE = 0.5
WINDOW_S = 3.0
VARIANTS = ("imm", "imm3", "imm-sig", "imm3-sig", "imm-persist", "imm3-agree", "imm3-lr@1", "imm3-st-state", "imm3-st-sig-state")
MIN_DURATION = 12.0


def _significance(f):
    """min(1, z / 2), z = |omega| / sigma_omega of one model's own estimate."""
    return min(1.0, abs(f.x[4, 0]) / max(np.sqrt(f.P[4, 4]), 1e-9) / 2.0)


class GatedIMM(TrackedIMM):
    """TrackedIMM handing the policy the turn rate (and state) of one variant."""

    def __init__(self, config, variant):
        super().__init__(config)
        self.variant = variant
        name, _, window = variant.partition("@")
        self.window = float(window) if window else 1.0
        self._history, self._ratios, self._times, self._t = [], [], [], 0.0

    def reset(self):
        super().reset()
        self._history, self._ratios, self._times, self._t = [], [], [], 0.0

    def update(self, z, R=None):
        result = super().update(z, R)
        if result.status == "accepted" and self.imm._imm is not None and "st" in self.imm.config.models:
            (ct, _), (st, _) = self._model("ct"), self._model("st")
            self._ratios.append(float(st.log_likelihood - ct.log_likelihood))
            self._times.append(self._t)
            while self._times and self._times[0] < self._t - self.window:
                self._times.pop(0)
                self._ratios.pop(0)
        return result

    def _model(self, name):
        k = self.imm.config.models.index(name)
        return self.imm.filters[k], self.imm.mu[k]

    @property
    def omega_t(self):
        base = TrackedIMM.omega_t.fget(self)
        if not self.imm.initialised or self.imm._imm is None or self.variant in ("imm", "imm3", "imm3-st-state"):
            return base
        ct, mu_ct = self._model("ct")
        if self.variant == "imm-sig":
            return float(ct.x[4, 0] * _significance(ct))
        if self.variant in ("imm3-sig", "imm3-st-sig-state"):
            st, _ = self._model("st")
            return float(st.x[4, 0] * _significance(st) + mu_ct * ct.x[4, 0])
        if self.variant == "imm-persist":
            w = ct.x[4, 0]
            signs = [np.sign(o) == np.sign(w) for o in self._history]
            share = np.mean(signs) if signs else 0.5
            return float(w * np.clip(2 * share - 1, 0.0, 1.0))
        if self.variant.startswith("imm3-lr"):
            st, _ = self._model("st")
            r = float(np.clip(sum(self._ratios), -50, 50))
            share = 1.0 / (1.0 + np.exp(-r))
            return float(share * st.x[4, 0] + (1 - share) * mu_ct * ct.x[4, 0])
        if self.variant == "imm3-agree":
            st, mu_st = self._model("st")
            w_ct, w_st = ct.x[4, 0], st.x[4, 0]
            agree = float(np.clip(w_ct / w_st, 0.0, 1.0)) if w_st != 0 else 0.0
            return float(mu_ct * w_ct + mu_st * w_st * agree)
        raise ValueError(self.variant)

    def predict(self, v, omega, T):
        super().predict(v, omega, T)
        self._t += T
        if self.imm.initialised and self.imm._imm is not None:
            self._history.append(self._model("ct")[0].x[4, 0])
            del self._history[:-int(round(WINDOW_S / T))]

    def estimate(self):
        out = super().estimate()
        if out is None or self.imm._imm is None or not self.variant.startswith("imm3-st"):
            return out
        st, mu_st = self._model("st")
        w = mu_st if self.variant == "imm3-st-state" else _significance(st)
        vx, vy, x1, x2, _ = st.x[:, 0]
        return tuple(float(a + w * (b - a)) for a, b in zip(out, (x1, x2, vx, vy)))


def _episode(item):
    variant, scenario = item
    model = "imm3" if variant.startswith("imm3") else "imm"
    scenario = scenario.replace(estimation=scenario.estimation.replace(model=model))
    config = scenario.controller.replace(horizon_mode="continuous", turn_fade=FADE)
    camera = sensing.CameraEKF(scenario.estimation, seed=scenario.seed)
    original = sensing._tracker
    sensing._tracker = lambda c, *a: GatedIMM(IMMConfig(filter=c.filter_config(), models=MODEL_SETS[c.model]), variant)
    try:  # simulate() resets the sensing, which builds its filter with sensing._tracker
        episode = simulation.simulate(scenario, config, camera)
        assert isinstance(camera.ekf, GatedIMM)
    finally:
        sensing._tracker = original
    return dict(episode.metrics)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--variants", default=",".join(VARIANTS))
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first", type=int, default=0)
    parser.add_argument("--walkers", default=",".join(scenarios.TABLE_I))
    parser.add_argument("--recordings", action="store_true")
    parser.add_argument("--processes", type=int, default=2)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    walkers = args.walkers.split(",")
    groups = [(w, scenarios.get(w).replace(seed=s)) for w in walkers for s in range(args.first, args.first + args.seeds)]
    if args.recordings:
        groups += [(n, scenarios.recorded(n, p, seed=p, min_duration=MIN_DURATION))
                   for n in pedestrians.RECORDINGS for p in pedestrians.people(n, MIN_DURATION)]
    names = list(dict.fromkeys(g for g, _ in groups))
    print(f"seeds {args.first}-{args.first + args.seeds - 1}")
    print("| variant | " + " | ".join(names) + " | closest while moving |\n|---|" + "---|" * (len(names) + 1), flush=True)
    out = {}
    for variant in args.variants.split(","):
        results = parallel_map(_episode, [(variant, s) for _, s in groups], processes=args.processes)
        cells, out[variant] = [], {}
        for name in names:
            runs = [r for (g, _), r in zip(groups, results) if g == name]
            arrived = [abs(r["approach_angle_error_deg"]) for r in runs
                       if r["arrived"] and r["approach_angle_error_deg"] is not None]
            won = sum(bool(r["intercepted"]) for r in runs)
            angle = float(np.mean(arrived)) if arrived else None
            out[variant][name] = {"angle_deg": angle, "intercepted": won, "runs": len(runs)}
            cells.append(f"{won} / {len(runs)}" if name in pedestrians.RECORDINGS
                         else f"{angle:.1f} deg, {100 * won / len(runs):.0f} %")
        moving = [r["min_distance_robot_moving_m"] for r in results if r["min_distance_robot_moving_m"] is not None]
        out[variant]["closest_moving_m"] = min(moving)
        print(f"| {variant} | " + " | ".join(cells) + f" | {min(moving):.2f} m |", flush=True)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=1)


if __name__ == "__main__":
    main()
