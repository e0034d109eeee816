"""The claims ``interception verify`` establishes, each with its method, status and figures.

Methods: "proof" (sympy simplifies an identity to zero, or a chain of
inequalities is checked branch by branch), "certificate" (branch and bound
with ball arithmetic, :mod:`.boxes`), "test" (falsification: sampling or
simulation that could find a counterexample and did not). Statuses: "proven",
"certified", "passed", "undecided" (nothing was shown false, nothing was
established), "failed" (a counterexample).

Every expression comes from ``derivations`` (sympy), so this module needs the
``verify`` extra (sympy and python-flint); the runtime never imports it.
"""

import hashlib
import json
import math
import pathlib
import sys
import time

import numpy as np

from . import boxes as B
from . import sampled as SC
from .enclose import tight

#: Quick (CI) and thorough budgets.
BUDGETS = {
    "quick": {"period_boxes": 60_000, "period_depth": 32, "period_targets": (0.02,), "period_gains": (),
              "period_gain_targets": (), "level_boxes": 4_000, "gains": ((1.5, 6.0), (0.75, 6.0), (3.0, 6.0),
                                                                     (1.5, 3.0), (1.5, 12.0)),
              "samples": 20_000, "policy_samples": 2_000, "deltas": (0.0, 0.05),
              "level_e_lo": (0.0,)},
    # One run must finish within an hour on two shared cores (a fifth of a core under load): at
    # about 1.6 ms of CPU per period box and 2 ms per level box, 200,000 boxes per period attempt
    # and per level row and 400,000 falsification samples per gain pair (95 s each) did not, so
    # those budgets are lowered; T_max over the gains is the record periods.json (see "note").
    "thorough": {"period_boxes": 60_000, "period_depth": 36, "period_targets": (0.02, 0.04, 0.06, 0.08, 0.1, 0.12),
                 "period_gains": (),
                 "period_gain_targets": (0.01, 0.02, 0.04, 0.06, 0.08, 0.1), "level_boxes": 4_000,
                 "gains": tuple((k1, k2) for k1 in (0.5, 1.0, 1.5, 2.0, 3.0) for k2 in (2.0, 4.0, 6.0, 9.0, 12.0)),
                 "samples": 20_000, "policy_samples": 50_000,
                 "deltas": (0.0, 0.001, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5),
                 "level_e_lo": (0.0, 0.5, 1.0),
                 "note": ("budgets lowered so that one run finishes within an hour on two shared cores under load "
                          "(about a fifth of a core): period_boxes 200,000 -> 60,000 per period tried (at 1.6 ms "
                          "per box), level_boxes 200,000 -> 4,000 per row (the moving-goal level dominated: 30 rows "
                          "at about 2 ms per box, 3.3 h), samples 400,000 -> 20,000 per gain pair (95 s per pair at "
                          "400,000), and no gains table (period_gains; T_max over the gains is the record "
                          "derivations/certify/periods.json); the depth limit, the periods, the deltas, the "
                          "distances and the gain pairs are the full thorough ones")},
}


#: The largest distance to the goal of the moving-goal certificate, m.
LEVEL_E_MAX = 3.0


def say(log, message):
    """Report progress through ``log`` (a callable taking a line), if given."""
    if log is not None:
        log(message)


def stderr_log(start=None):
    """A progress log to stderr, each line stamped with the wall time since ``start``."""
    start = time.perf_counter() if start is None else start
    return lambda message: print(f"[{time.perf_counter() - start:7.1f} s] {message}", file=sys.stderr, flush=True)


def claim(id, statement, method, status, **figures):
    return {"id": id, "statement": statement, "method": method, "status": status, "figures": figures}


def defaults():
    """The shipped controller's parameters, read by name from its configuration."""
    from interception.control.controller import ControllerConfig

    c = ControllerConfig()
    names = ("k1", "k2", "v_max", "omega_max", "T", "d_stop", "stop_margin", "e_switch", "brake")
    return {n: float(getattr(c, n)) for n in names}


# ------------------------------------------------------------------ claim 5: the paper's proofs
def proofs():
    import sympy as sp
    from derivations import control as ctl
    from derivations import lyapunov as lyap
    from derivations.symbols import theta_e

    out = []
    zero = sp.simplify(lyap.closed_loop_identity) == 0
    out.append(claim("lyapunov-identity", "Along eq. (15), V_dot = -k1 (1 + |v_t| cos^2 sigma) e^2 cos^2 alpha "
                     "- k2 alpha^2 (eq. 18, third line) identically.", "proof", "proven" if zero else "failed",
                     residual=str(lyap.closed_loop_identity)))
    semidef = sp.simplify(lyap.V_dot_on_invariant_candidate) == 0
    out.append(claim("semidefinite", "V_dot = 0 on the whole set {e = 0, alpha = 0}: negative semi-definite, "
                     "not definite as eq. (18) prints.", "proof", "proven" if semidef else "failed",
                     value_on_set=str(lyap.V_dot_on_invariant_candidate)))
    lasalle = sp.simplify(lyap.alpha_rate_on_set + ctl.gain * theta_e) == 0
    out.append(claim("lasalle-step", "On {e = 0}, d alpha/dt -> -k1 (1 + |v_t| cos^2 sigma) theta_e as alpha -> 0, "
                     "so the largest invariant set has theta_e = 0 (eq. 23, needs k1 > 0 only).", "proof",
                     "proven" if lasalle else "failed", limit=str(lyap.alpha_rate_on_set)))
    sat = sp.simplify(lyap.saturation_identity) == 0
    out.append(claim("saturation-lemma", "Scaling (v, omega) by one factor lambda in (0, 1] scales V_dot by lambda "
                     "(eq. 18 is linear in the commands): common-factor saturation keeps V_dot <= 0.", "proof",
                     "proven" if sat else "failed", residual=str(lyap.saturation_identity)))
    return out


def errata(run_tests=True):
    """Each erratum: "proof" where the paper's and the derived forms are sympy objects that
    differ at an exact rational point; otherwise the erratum's own test, run."""
    import sympy as sp
    from derivations import errata as E

    out, tests = [], []
    for err in E.ERRATA:
        differs = _differs(err.paper, err.derived)
        if differs is not None:
            out.append(claim(f"erratum-{err.key}", f"Eq. {err.equations}: {err.title}.", "proof", "proven",
                             differs_at=differs, test=err.test))
        else:
            tests.append(err)
            out.append(claim(f"erratum-{err.key}", f"Eq. {err.equations}: {err.title}.", "test", "undecided",
                             test=err.test))
    if run_tests and tests:
        results = _run_tests([err.test for err in tests])
        for c in out:
            if c["method"] == "test":
                r = results.get(c["figures"]["test"])
                if r is not None:
                    c["status"] = "passed" if r == "passed" else "failed"
                    c["figures"]["outcome"] = r
                else:
                    c["figures"]["outcome"] = "not run (the test suite is not beside the package)"
    return out


def _differs(paper, derived):
    """An exact rational point where two sympy expressions (or matrices) differ, or None."""
    import sympy as sp

    if not all(isinstance(o, (sp.Expr, sp.MatrixBase)) for o in (paper, derived)):
        return None
    a, b = sp.Matrix([paper]) if isinstance(paper, sp.Expr) else paper, None
    b = sp.Matrix([derived]) if isinstance(derived, sp.Expr) else derived
    if a.shape != b.shape:
        return {"shapes": [list(a.shape), list(b.shape)]}
    diff = a - b
    symbols = sorted(diff.free_symbols, key=str)
    for k in range(1, 6):
        point = {s: sp.Rational(k * (i + 2), 7) for i, s in enumerate(symbols)}
        value = diff.subs(point)
        value = value.applyfunc(lambda x: sp.nsimplify(sp.simplify(x)))
        if any(x.is_nonzero for x in value):
            return {str(s): str(v) for s, v in point.items()}
    return None


def _run_tests(node_ids):
    """{node id: "passed" | "failed"} for the named tests, when tests/ is beside the package."""
    import pathlib
    import subprocess
    import sys

    root = pathlib.Path(__file__).resolve().parents[2]
    ids = [n for n in node_ids if (root / n.split("::")[0]).exists()]
    if not ids:
        return {}
    proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rA", "-p", "no:cacheprovider", *ids],
                          cwd=root, capture_output=True, text=True)
    out = {}
    for line in proc.stdout.splitlines():
        for word, status in (("PASSED ", "passed"), ("FAILED ", "failed"), ("ERROR ", "failed")):
            if line.startswith(word):
                out[line[len(word):].split(" ")[0]] = status
    return out


# ------------------------------------------------------------------ claim 1: the sampled loop
#: The region of the sampled-loop certificate: the excluded neighbourhood N = {e < e0, |alpha| < a0},
#: the largest distance to the goal (m) and target speed (m/s).
PERIOD_REGION = {"excluded": (0.2, 0.1), "e_max": 15.0, "vt_max": 2.0}


def certified_period(fns, params, targets, boxes, depth, region, log=None):
    """The largest of the (ascending) ``targets`` certified over ``region``, trying each in turn
    until one is not; returns (T_max, the figures of each attempt)."""
    t_max, tried = 0.0, []
    for t in targets:
        start = time.process_time()
        cert = SC.prove_period(fns, params, region, t, max_boxes=boxes, max_depth=depth)
        ok = cert["T_max"] >= t
        tried.append({"T": t, "certified": ok, "boxes_proven": cert["boxes_proven"],
                      "boxes_undecided": cert["boxes_undecided"], "splits": cert["splits"],
                      "proven_volume_fraction": cert["proven_volume_fraction"],
                      "worst_undecided": cert["worst_undecided"][:3], "cpu_seconds": round(time.process_time() - start, 1)})
        say(log, f"sampled loop (k1, k2) = {tuple(params[:2])}, T = {t}: {'certified' if ok else 'not certified'}, "
                 f"{cert['boxes_proven'] + cert['splits']} boxes, {tried[-1]['cpu_seconds']} s CPU")
        if not ok:
            break
        t_max = t
    return t_max, tried


def sampled_loop(budget, log=None):
    import sympy as sp
    from derivations import sampled as S

    d = defaults()
    params = (d["k1"], d["k2"], d["v_max"], d["omega_max"])
    excluded, e_max, vt_max = PERIOD_REGION["excluded"], PERIOD_REGION["e_max"], PERIOD_REGION["vt_max"]
    e_min = d["e_switch"]
    region = SC.region(e_min, e_max, vt_max, excluded)
    fns = SC.functions()
    start = time.process_time()
    t_max, tried = certified_period(fns, params, budget["period_targets"], budget["period_boxes"],
                                    budget["period_depth"], region, log)
    gains_table = []
    for k1, k2 in budget["period_gains"]:
        t, runs = certified_period(fns, (k1, k2, d["v_max"], d["omega_max"]), budget["period_gain_targets"],
                                   budget.get("period_gain_boxes", budget["period_boxes"]), budget["period_depth"],
                                   region, log)
        gains_table.append({"k1": k1, "k2": k2, "T_max": t, "boxes": sum(r["boxes_proven"] + r["splits"] for r in runs)})
    seconds = time.process_time() - start
    where = (f"e in [{e_min}, {e_max}] m (e >= e_switch: eq. 14 runs), alpha, theta_e in [-pi, pi], "
             f"|v_t| <= {vt_max} m/s, outside N = {{e < {excluded[0]} m and |alpha| < {excluded[1]} rad}}")
    first = claim(
        "sampled-loop-certificate",
        f"Fixed goal, eq. (14) saturated by a common factor (or any smaller factor: the brake) and held for T "
        f"(exact unicycle flow): V(k+1) < V(k) for every state with {where}, for every T in (0, T_max].",
        "certificate", "certified" if t_max > 0 else "undecided", T_max=t_max, shipped_T=d["T"],
        covers_shipped_T=t_max >= d["T"], approach=("Taylor in T with the Lagrange remainder (h0 + T/2 h1 + T^2/6 h2, "
                                                  "h2 bounded over an a priori enclosure of the flow tightened by "
                                                  "Picard's operator; h0 + T/2 h1 also as lambda times the reduced "
                                                  "bracket), ball arithmetic"),
        attempts=tried, table=gains_table, excluded=list(excluded), cpu_seconds=round(seconds, 2), gains=params)
    # falsification: the smallest T at which a sampled state's V grows over the sample, per gain pair
    V1 = sp.lambdify(S.hold_rate_args, S.V_moved, "numpy")
    rng = np.random.default_rng(12)
    rows = []
    for k1, k2 in budget["gains"]:
        rows.append({"k1": k1, "k2": k2, **_first_increase(V1, (k1, k2, d["v_max"], d["omega_max"]),
                                                               budget["samples"], rng, e_min, e_max, vt_max, excluded)})
        say(log, f"sampled loop falsification (k1, k2) = {(k1, k2)}: T_increase = {rows[-1]['T_increase']}")
    default_row = next((r for r in rows if (r["k1"], r["k2"]) == (d["k1"], d["k2"])), rows[0])
    ok = default_row["T_increase"] is None or default_row["T_increase"] > d["T"]
    second = claim(
        "sampled-loop-test",
        f"Falsification of the same claim at the shipped T = {d['T']} s and its gains: sampled states "
        f"(with {where}) whose V grows over one sample of T. Per (k1, k2): the smallest T found with an increase.",
        "test", "passed" if ok else "failed", samples=budget["samples"], table=rows,
        T_increase_default=default_row["T_increase"])
    return [first, second]


def _first_increase(V1, params, n, rng, e_min, e_max, vt_max, excluded):
    """The smallest T on a grid at which some of n sampled states has V(T) > V(0) (relative 1e-12)."""
    e = np.exp(rng.uniform(np.log(e_min), np.log(e_max), n))
    # half the samples near alpha = 0, where V_dot = 0 is closest
    alpha = np.where(rng.random(n) < 0.5, rng.uniform(-np.pi, np.pi, n), rng.normal(0.0, 0.15, n))
    alpha = np.clip(alpha, -np.pi, np.pi)
    theta_e = rng.uniform(-np.pi, np.pi, n)
    vt = rng.uniform(0.0, vt_max, n)
    keep = ~((e < excluded[0]) & (np.abs(alpha) < excluded[1]))
    e, alpha, theta_e, vt = e[keep], alpha[keep], theta_e[keep], vt[keep]
    V0 = 0.5 * (e ** 2 + alpha ** 2 + theta_e ** 2)
    for T in np.geomspace(0.002, 0.5, 60):
        # states the robot cannot reach within the sample (there the continued angles are exact)
        grow = (V1(e, alpha, theta_e, vt, T, *params) - V0 > 1e-12 * (1 + V0)) & (e > params[2] * T / 0.9)
        if np.any(grow):
            i = int(np.argmax(grow))
            return {"T_increase": float(T), "at": [float(e[i]), float(alpha[i]), float(theta_e[i]), float(vt[i])]}
    return {"T_increase": None, "at": None}


# ------------------------------------------------------------------ claim 2: the moving goal
def moving_goal(budget, log=None):
    from derivations import lyapunov as lyap
    from derivations import sampled as S
    from derivations.arb import lambdify_arb
    from derivations.symbols import alpha, e, theta_e

    d = defaults()
    worst = lambdify_arb(S.moving_goal_args, [S.moving_goal_worst], "worst")
    V = lambdify_arb((e, alpha, theta_e), [lyap.V], "V")
    e_max, vt_max = LEVEL_E_MAX, 2.0
    rows, status = [], "certified"
    start = time.perf_counter()
    params = (d["k1"], d["k2"], d["v_max"], d["omega_max"])
    value = lambda e_, a_, t_, vt_: V(e_, a_, t_)[0]
    for e_lo in budget["level_e_lo"]:
        e_min = max(d["e_switch"], e_lo)
        box = [(e_min, e_max), (-SC.PI, SC.PI), (-SC.PI, SC.PI), (0.0, vt_max)]
        seen = -math.inf  # a point violating V_dot < 0 for delta violates it for every larger delta
        for delta in sorted(budget["deltas"]):
            # the natural enclosure, and the mean value form where it does not decide
            fn = tight(worst, 4, (delta, 0.0, *params))
            c, c_seen, out = B.max_where_not_proven(fn, value, box, max_depth=60, max_boxes=budget["level_boxes"],
                                                    log=(0,))
            seen = max(seen, c_seen)
            c = max(c, seen, 0.0)  # -inf: V_dot < 0 on the whole box
            r = math.sqrt(2 * c)
            rows.append({"delta": delta, "e_min": e_min, "c": c, "inside_box": c < e_max ** 2 / 2,
                         "c_lower": seen if math.isfinite(seen) else None,
                         "e_bound": r, "alpha_bound": min(math.pi, r), "theta_e_bound": min(math.pi, r),
                         "boxes": out.proven + out.failed + out.undecided + out.splits,
                         "exhausted_budget": bool(out.undecided)})
            say(log, f"moving goal e_min = {e_min}, delta = {delta}: c = {c:.6g}, {rows[-1]['boxes']} boxes, "
                     f"{time.perf_counter() - start:.1f} s")
    seconds = time.perf_counter() - start
    return [claim(
        "moving-goal-level",
        f"Goal moving at speed <= delta (heading fixed): V_dot < 0 at every point of the box "
        f"(e in [e_min, {e_max}] m, alpha, theta_e in [-pi, pi], |v_t| <= {vt_max} m/s) with V > c(delta); "
        "so the errors enter and stay in {V <= c(delta)} while they stay in the box (e_min = e_switch: "
        "the whole region of eq. 14; a larger e_min: they leave {V <= c} only through e < e_min). "
        "c_lower: V at a point where V_dot >= 0, so no smaller level holds.",
        "certificate", status, table=rows, seconds=round(seconds, 2))]


# ------------------------------------------------------------------ claim 3: safety
def safety(budget):
    import sympy as sp
    from derivations import safety as S

    d = defaults()
    proven = (sp.simplify(S.chord_length_squared - S.chord_length_claimed) == 0
              and all(sp.simplify(gap) == 0 or sp.simplify(gap - S.T * (S.v_max - S.brake * (S.stop_margin + S.e_switch + S.v_max * S.T))) == 0
                      for _, gap, _ in S.margin_cases())
              and S.bound_slopes() == [1, 1 - S.brake * S.T])
    values = {S.d_stop: d["d_stop"], S.stop_margin: d["stop_margin"], S.e_switch: d["e_switch"],
              S.v_max: d["v_max"], S.T: d["T"], S.brake: d["brake"]}
    eps_star = float(S.eps_star.subs(values))
    brake_ok = d["brake"] * d["T"] <= 1
    first = claim(
        "safety-stop",
        "If the estimated distance is within epsilon of the true one and the estimate is current, the robot "
        "moves only while the true distance exceeds d_stop + stop_margin + e_switch + v_max T - epsilon, and "
        "by its own motion (one sample at the commanded speed included) never comes closer than "
        "d_stop + eps_star - epsilon: never inside d_stop for epsilon <= eps_star, and eps_star >= stop_margin + e_switch. "
        "Beyond eps_star the robot can come inside d_stop by at most epsilon - eps_star.",
        "proof", "proven" if proven and brake_ok else "failed",
        eps_star=eps_star, stop_margin=d["stop_margin"], e_switch=d["e_switch"],
        eps_star_formula=str(S.eps_star), measured_ekf_error={"sd": 0.04, "max": 0.09, "episodes": 200},
        shipped_error_within=0.09 <= eps_star, brake_T=d["brake"] * d["T"])
    second = policy_rule(budget["policy_samples"])
    return [first, second]


def policy_rule(n, seed=3):
    """Falsify the two properties of the policy the proof uses, on the shipped casadi policy:
    v = 0 when the estimated distance is at most the stop threshold (or when latched), and
    |v| <= min(v_max, brake (d_hat - d_stop)) otherwise. Inputs are passed by name."""
    from interception.control import policy as P
    from interception.control.controller import ControllerConfig

    fn = P.policy()
    cfg = ControllerConfig()
    rng = np.random.default_rng(seed)
    params = {name: float(getattr(cfg, name)) for name in P.PARAMETERS if hasattr(cfg, name)}
    params.setdefault("tau", cfg.horizon * cfg.T)
    D = cfg.d_stop + cfg.stop_margin + cfg.e_switch + cfg.v_max * cfg.T
    dist = np.concatenate([rng.uniform(0.0, 2 * D, n // 2), D + rng.normal(0, 0.01, n - n // 2)])
    dist = np.abs(dist)
    bearing = rng.uniform(-np.pi, np.pi, n)
    speed = rng.uniform(0, 2.0, n)
    heading = rng.uniform(-np.pi, np.pi, n)
    latched = (rng.random(n) < 0.2).astype(float)
    inputs = {"xi1": dist * np.cos(bearing), "xi2": dist * np.sin(bearing),
              "vtx_R": speed * np.cos(heading), "vty_R": speed * np.sin(heading),
              "v_prev": np.zeros(n), "omega_prev": np.zeros(n), "stopped": latched}
    names = fn.name_in()
    args = {k: v.reshape(1, -1) for k, v in inputs.items() if k in names}
    args.update({k: v for k, v in params.items() if k in names})
    res = fn.map(n)(**args)
    v = np.asarray(res["v"]).ravel()
    limit = np.minimum(cfg.v_max, np.maximum(cfg.brake * (dist - cfg.d_stop), 1e-9))
    in_band = (dist <= D) | (latched > 0)
    moved_in_band = int(np.sum(in_band & (np.abs(v) > 0)))
    over_limit = int(np.sum(np.abs(v) > limit * (1 + 1e-12)))
    missing = sorted(set(names) - set(args))
    return claim(
        "safety-policy-rule",
        "The shipped policy commands v = 0 whenever the estimated distance is at most "
        "d_stop + stop_margin + e_switch + v_max T or the stop is latched, and |v| <= min(v_max, brake (d - d_stop)) "
        "otherwise: the premises of the safety proof (inputs passed by name).",
        "test", "passed" if moved_in_band == 0 and over_limit == 0 else "failed",
        samples=n, moved_in_band=moved_in_band, over_speed_limit=over_limit,
        moving_samples=int(np.sum(np.abs(v) > 0)), inputs_left_at_default=missing)


# ------------------------------------------------------------------ claim 4: motion limits
#: The distances from the goal (m) above which the growth of V under the rate limits is bounded.
GROWTH_E_MIN = (0.05, 0.2, 0.5, 1.0)


def growth_box(e_min, e_max, T, v_max, omega_max):
    """Where the errors can be within T of a sample with e in [e_min, e_max], alpha, theta_e in
    [-pi, pi], under any commands within the limits (``derivations.sampled.reach``; the angles
    continued, not wrapped)."""
    e_low = e_min - v_max * T
    if not e_low > 0:
        raise ValueError(f"e_min must exceed v_max T = {v_max * T:g} m, got {e_min}")
    r = (omega_max + v_max / e_low) * T
    return [(e_low, e_max + v_max * T), (-SC.PI - r, SC.PI + r), (-SC.PI - r, SC.PI + r)]


def motion_limits(budget=None):
    import sympy as sp
    from derivations import rate_limits as RL
    from derivations.arb import lambdify_arb

    d = defaults()
    budget = budget or BUDGETS["quick"]
    linear = sp.simplify(RL.linear_residual) == 0
    g = lambdify_arb(RL.growth_args, [RL.growth_rate], "growth", key="rate_limits")
    fn = lambda e_, a_, t_: g(e_, a_, t_, d["v_max"], d["omega_max"])[0]
    e_max = PERIOD_REGION["e_max"]
    rows, start = [], time.process_time()
    for e_min in budget.get("growth_e_min", GROWTH_E_MIN):
        box = growth_box(e_min, e_max, d["T"], d["v_max"], d["omega_max"])
        upper, seen, examined = B.max_bound(fn, box, rtol=budget.get("growth_rtol", 1e-2),
                                            max_boxes=budget.get("growth_boxes", 5_000))
        rows.append({"e_min": e_min, "rate_bound": upper, "rate_seen": seen, "step_bound": upper * d["T"],
                     "boxes": examined})
    ok = linear and all(math.isfinite(r["rate_bound"]) for r in rows)
    return [claim(
        "motion-limits",
        "With acceleration (rate) limits on (v, omega), which are not a common factor: eq. (18) is linear in the "
        "commands, V_dot = p v + q omega (proof), and the limited commands stay within |v| <= v_max, "
        "|omega| <= omega_max, so over one sample from a state with e >= e_min (e <= "
        f"{e_max} m, any angles) V(k+1) - V(k) <= T sup(v_max |p| + omega_max |q|) over the errors reachable "
        "within T (certificate): step_bound per e_min. Against eq. (14)'s command the limits add at most "
        "|p| |v - v*| + |q| |omega - omega*| to the rate at the sample. rate_seen: the rate at a point, so the "
        "supremum lies in [rate_seen, rate_bound].",
        "certificate", "certified" if ok else "failed", linear_residual=str(RL.linear_residual), T=d["T"],
        v_max=d["v_max"], omega_max=d["omega_max"], table=rows, cpu_seconds=round(time.process_time() - start, 2),
        limit_parameters=["a_max", "alpha_max"])]


def motion_limits_tested(n=200, seed=5):
    """Falsify safety under the deceleration limit, and measure what the rate limits do to V.

    Safety: ``n`` robots at the largest speed the policy allows at a distance d0
    (min(v_max, brake (d0 - d_stop), stopping_speed)), facing a person who walks
    towards them at c, with exact sensing and a_max, alpha_max drawn at random:
    while the robot drives towards the person, the true distance must stay at
    least d_stop. V: on the Table I walkers with the robot class's limits
    (perfect sensing), the largest one-step increase of V (eq. 17) on the steps
    where a limit changed the command and on those where none did."""
    from interception import generated as G
    from interception.simulation import scenarios
    from interception.control.controller import ControllerConfig, InterceptionController
    from interception.simulation.simulation import simulate

    rng = np.random.default_rng(seed)
    violations, closest = 0, math.inf
    for _ in range(n):
        d0, c, a_max, bearing = rng.uniform(1.2, 6.0), rng.uniform(0, 1.4), rng.uniform(0.3, 3.0), rng.uniform(-0.3, 0.3)
        cfg = ControllerConfig(a_max=a_max, alpha_max=2.0, allow_reverse=False, stop_margin=0.0)
        x = d0 - cfg.d_stop
        ctrl = InterceptionController(cfg)
        ctrl._last = (min(cfg.v_max, cfg.brake * x, float(G.stopping_speed(x - cfg.stop_margin, c, cfg.T, a_max))),
                      0.0)
        pose, person = np.zeros(3), d0 * np.array([np.cos(bearing), np.sin(bearing)])
        velocity = -c * person / d0
        for _ in range(500):
            cmd = ctrl(*(float(o) for o in G.relative_state(*pose, *person, *velocity)))
            distance = float(np.hypot(*(person - pose[:2])))
            if cmd.v * np.cos(cmd.bearing) > 0:
                closest = min(closest, distance)
                violations += distance < cfg.d_stop - 1e-9
            if (cmd.v == 0 and cmd.mode == "stop") or distance < 0.2:
                break
            pose = np.array([float(o) for o in G.unicycle_step(*pose, cmd.v, cmd.omega, cfg.T)])
            person = person + velocity * cfg.T
    growth = {"limited": -math.inf, "unlimited": -math.inf}
    limited_steps = steps = 0
    for name in scenarios.TABLE_I:
        sc = scenarios.get(name)
        cfg = sc.controller.replace(**scenarios.ROBOT_LIMITS, allow_reverse=False)
        ep = simulate(sc, cfg)
        free = InterceptionController(sc.controller)
        end = ep.arrival_index if ep.arrival_index is not None else len(ep.t) - 1
        for k in range(end):
            want = free(*ep.estimate[k])
            free.reset()
            limited = abs(want.v - ep.command[k, 0]) + abs(want.omega - ep.command[k, 1]) > 1e-12
            key = "limited" if limited else "unlimited"
            growth[key] = max(growth[key], float(ep.V[k + 1] - ep.V[k]))
            limited_steps += limited
            steps += 1
    return [claim(
        "motion-limits-safety",
        "With a deceleration limit a_max and the distance known (an estimate within stop_margin of the true "
        "one; the camera's error beyond it is used up inside d_stop, book: results) the robot never closes "
        "below d_stop by its own motion, against a "
        "person walking towards it at up to 1.4 m/s: the speed limit includes the root v_stop of "
        "v^2 / (2 a_max) + v (T + c / a_max) + c T = d - d_stop (derivations/arrival.py). The rate limits are not "
        "a common factor of (v, omega), so Theorem 1's V_dot <= 0 holds only on the steps where no limit changes "
        "the command; the growth of V on the others is measured, not bounded.",
        "test", "passed" if violations == 0 else "failed",
        rollouts=n, violations=int(violations), closest_while_closing_m=closest,
        table_i_steps=steps, limited_steps=int(limited_steps),
        max_V_increase_per_step_limited=growth["limited"], max_V_increase_per_step_unlimited=growth["unlimited"])]


def run(thorough=False, run_tests=True, log=None):
    """Every claim, in the order of the report; ``log``: a callable told of each step's progress."""
    budget = BUDGETS["thorough" if thorough else "quick"]
    out = []
    out += sampled_loop(budget, log)
    out += moving_goal(budget, log)
    say(log, "safety")
    out += safety(budget)
    say(log, "motion limits")
    out += motion_limits(budget)
    out += motion_limits_tested()
    say(log, "proofs and errata")
    out += proofs()
    out += errata(run_tests=run_tests)
    say(log, "done")
    return out


# ------------------------------------------------------------------ the thorough record's key
#: The certifier's files that decide the certificates' figures, besides the printed functions.
CERTIFIER_CODE = ("boxes.py", "enclose.py", "sampled.py", "claims.py", "../arb.py")


def certificate_sources():
    """The printed ball functions the three certificates evaluate (claims 1, 2 and 4)."""
    from derivations import lyapunov as lyap
    from derivations import rate_limits as RL
    from derivations import sampled as S
    from derivations.arb import lambdify_arb
    from derivations.symbols import alpha, e, theta_e

    sources = list(SC.functions()["sources"])
    sources.append(lambdify_arb(S.moving_goal_args, [S.moving_goal_worst], "worst").source)
    sources.append(lambdify_arb((e, alpha, theta_e), [lyap.V], "V").source)
    sources.append(lambdify_arb(RL.growth_args, [RL.growth_rate], "growth", key="rate_limits").source)
    return sources


def certificate_key(budget):
    """SHA-256 of what the certificates' figures depend on: the printed ball functions, the
    certifier's sources (``CERTIFIER_CODE``) and the budget. The thorough record
    (``thorough.json``) carries the key it was made with; a test checks that it is current."""
    h = hashlib.sha256()
    for src in certificate_sources():
        h.update(src.encode() + b"\0")
    here = pathlib.Path(__file__).parent
    for name in CERTIFIER_CODE:
        h.update(name.encode() + b"\0" + (here / name).read_bytes() + b"\0")
    h.update(json.dumps(budget, sort_keys=True).encode())
    return h.hexdigest()
