"""Certified sampling period of the loop that runs (claim 1).

Over the working box of errors (e, alpha, theta_e) and target speeds, with the
goal fixed, the commands of eq. (14) saturated by the common factor and held
for T, V of eq. (17) changes over the sample by (``derivations.sampled``,
Taylor in T with the Lagrange remainder)

    V(k+1) - V(k) = T (h0 + T/2 h1 + T^2/6 h2(xi)),   xi in [0, T],

h0 = lambda V_dot of eq. (18) at the sample (< 0 outside {e = 0, alpha = 0}),
h1 = d/ds of V_dot along the held flow at the sample, h2 = its second
derivative at the errors after xi. For a box X of states and T <= t_hi let
R >= h2 over the errors reachable within T from X (an a priori enclosure of
the flow, ``derivations.sampled.reach``) and c = max(R, 0) / 6. For each state
of X, g(T') = h0 + T'/2 h1 + c T'^2 is convex in T' and bounds the bracket
above for T' <= T; h0 < 0 (proven: eq. 18 and the saturation lemma), so if
g(T) < 0 on X (:func:`bracket_upper`: h0 and h1 kept together, and also as
lambda times the reduced bracket, which near the origin is what decides; the
mean value form in the state where neither does), then V(k+1) < V(k) from
every state of X for every period in (0, T].
:func:`prove_period` splits the region depth first until every box holds at
the target period (certified) or some box is left at the depth limit or the
budget (undecided); :func:`certify_period` instead bisects each box's own
period, best first, for the largest T_max the budget reaches.

A smaller speed limit (the brake near the person) lowers the common factor,
and a common factor mu scales the held flow's time (the unicycle under
(mu v, mu omega) for s is the unicycle under (v, omega) for mu s), so the
certificate covers every smaller factor too.
"""

import heapq
import itertools
import math

import flint

from . import boxes as B
from derivations.arb import _mul

from .enclose import tight

PI = math.nextafter(math.pi, 4.0)  # above pi: the box covers (-pi, pi]


def functions():
    """The arb functions of the derivations, for :func:`certify_period`.

    ``bracket(e, alpha, theta_e, v_t, T, k1, k2, v_max, omega_max)`` = h0 + T/2 h1;
    ``reduced`` = h0 + T/2 h1 over lambda, of the same and the held commands; ``saturation`` = lambda;
    ``moved`` = the errors after s and the held commands; ``d2`` = h2 of those;
    ``along`` = the rate along the exact flow (for the falsification at the limiting box).
    """
    from derivations import sampled as S
    from derivations.arb import lambdify_arb

    h0 = lambdify_arb(S.hold_rate_args, [S.hold_rate_at_sample], "h0", key="sampled")
    h1 = lambdify_arb(S.hold_rate_args, [S.hold_rate_d1_factored], "h1f", key="sampled")

    def bracket(e, alpha, theta_e, vt, t, *params):
        return (h0(e, alpha, theta_e, vt, t, *params)[0] + t / 2 * h1(e, alpha, theta_e, vt, t, *params)[0],)

    held = lambdify_arb(S.hold_rate_args, [S.held["v"], S.held["omega"]], "held", key="sampled")
    reduced = lambdify_arb(S.bracket_reduced_args, [S.bracket_reduced], "reduced", key="sampled")
    saturation = lambdify_arb(S.hold_rate_args, [S.saturation], "saturation", key="sampled")
    reach = lambdify_arb(S.reach_args, list(S.reach), "reach", key="sampled")
    d2 = lambdify_arb(S.rate_args, [S.rate_d2], "d2", key="sampled")
    rates = lambdify_arb(S.rate_args, list(S._flow), "rates", key="sampled")
    sources = [f.source for f in (h0, h1, held, reduced, saturation, reach, d2, rates)]
    return {"bracket": bracket, "held": held, "reduced": reduced, "saturation": saturation, "reach": reach,
            "d2": d2, "rates": rates, "along": None, "sources": sources}


def _along():
    from derivations import sampled as S
    from derivations.arb import lambdify_arb

    return lambdify_arb(S.hold_rate_args, [S.hold_rate], "along", key="sampled")


#: Picard steps that tighten the a priori enclosure of the flow (``reach``) before h2 is bounded on it.
PICARD = 4


def reachable(fns, xs, held, t, picard=PICARD):
    """Balls containing the errors (e, alpha, theta_e) at every s in [0, t] from the box ``xs`` under
    commands in the balls ``held``, or None where the enclosure reaches e <= 0.

    ``reach`` (rates bounded by |v| and |v| / e) gives a valid enclosure X; then, if the flow
    stays in X, x(s) = x(0) + int_0^s f lies in x(0) + [0, t] f(X) (f the fixed-goal rates of
    eqs. 10-12 under the held commands), so X ∩ (X0 + [0, t] f(X)) is one too (Picard's
    operator). It matters near alpha = 0: there |alpha_dot| <= |omega| + |v| / e is far above
    the true |omega - v sin(alpha) / e|, and the crude X makes h2 several times wider.
    """
    widths = fns["reach"](xs[0], *held, flint.arb(t))
    moved = [x + flint.arb(0, w.upper()) if w.is_finite() else w for x, w in zip(xs[:3], widths)]
    if not (moved[0].is_finite() and moved[0].lower() > 0):
        return None
    span = flint.arb(0).union(flint.arb(t))
    for _ in range(picard):
        rates = fns["rates"](*moved, *held)
        if not all(r.is_finite() for r in rates):
            break
        moved = [m.intersection(x0 + _mul(span, r)) for m, x0, r in zip(moved, xs[:3], rates)]
    return moved


def held_commands(fns, xs, params):
    """Balls of the held commands (lambda v, lambda omega) over the box ``xs``: their enclosure within
    the limits (the saturation keeps |lambda v| <= v_max and |lambda omega| <= omega_max: its cases,
    proven)."""
    return [h.intersection(flint.arb(0, m)) for h, m in zip(fns["held"](*xs, 0.0, *params), params[2:4])]


def upper_end(y):
    """The upper end of a ball as a float (inf when it is not finite)."""
    return float(y.upper()) if y.is_finite() else math.inf


#: When the mean value form encloses h0 + t/2 h1: "mostly negative" (where the other forms do not
#: prove it negative but the natural enclosure's upper end is at most its lower end's magnitude),
#: "undecided" (wherever the other forms do not prove it negative) or "never".
MEAN_VALUE = ("mostly negative", "undecided", "never")


def bracket_upper(fns, xs, t, params, held=None, mean_value="mostly negative"):
    """An upper bound (a float, inf if none) of h0 + t/2 h1 over the box ``xs``, the least of its forms.

    The natural enclosure of h0 + t/2 h1; lambda times the reduced bracket
    (``derivations.sampled.bracket_reduced``, its held commands within the limits), bounded by
    lambda's lower end where the reduced bracket is negative (lambda > 0) and by its upper end
    otherwise; and, as ``mean_value`` says, the natural enclosure intersected with the mean value
    form. Each contains every value over the box, so their least upper end bounds it.
    """
    if mean_value not in MEAN_VALUE:
        raise ValueError(f"mean_value must be one of {MEAN_VALUE}, got {mean_value!r}")
    params = tuple(params)
    y = fns["bracket"](*xs, t, *params)[0]
    u = upper_end(y)
    held = held_commands(fns, xs, params) if held is None else held
    r = fns["reduced"](*xs, t, *params, *held)[0]
    lam = fns["saturation"](*xs, t, *params)[0]
    if r.is_finite() and lam.is_finite() and lam > 0:
        # lambda r <= lambda r_hi <= (lambda_lo if r_hi < 0 else lambda_hi) r_hi, rounded up
        end = lam.lower() if r.upper() < 0 else lam.upper()
        u = min(u, upper_end(flint.arb(r.upper()) * end))
    if u < 0 or mean_value == "never" or not y.is_finite():
        return u
    if mean_value == "mostly negative" and y.upper() > -y.lower():
        return u
    return min(u, upper_end(tight(fns["bracket"], 4, (t, *params))(*xs)))


def remainder(fns, xs, t, params, picard=PICARD, held=None):
    """An upper bound of h2 over the errors reachable within t from the box ``xs``, or a non-finite ball."""
    held = held_commands(fns, xs, params) if held is None else held
    moved = reachable(fns, xs, held, t, picard)
    if moved is None:
        return flint.arb("nan")
    return fns["d2"](*moved, *held)[0]


def region(e_min, e_max, vt_max, excluded=None):
    """The working box minus the neighbourhood ``excluded = (e0, a0)`` = {e < e0, |alpha| < a0}."""
    full = [(e_min, e_max), (-PI, PI), (-PI, PI), (0.0, vt_max)]
    if not excluded:
        return [full]
    e0, a0 = excluded
    if not e_min < e0 < e_max:
        raise ValueError(f"the excluded e0 must lie in ({e_min}, {e_max}), got {e0}")
    return [
        [(e0, e_max), (-PI, PI), (-PI, PI), (0.0, vt_max)],
        [(e_min, e0), (a0, PI), (-PI, PI), (0.0, vt_max)],
        [(e_min, e0), (-PI, -a0), (-PI, PI), (0.0, vt_max)],
    ]


def box_period(fns, params, b, t_hi, target=None, refine=7):
    """The largest T <= t_hi (by bisection on a log scale) for which V(k+1) < V(k) is certified on
    box ``b`` for every period in (0, T]; 0 if none. With ``target``: target if it is certified, else 0."""
    xs = B.balls(b)
    params = tuple(params)

    # h0 = lambda V_dot of eq. (18) <= 0 everywhere (the closed-loop identity and the saturation
    # lemma, proven): the convex bound is then <= 0 on (0, T] once it is < 0 at T.
    held = held_commands(fns, xs, params)

    def holds(t):
        u = bracket_upper(fns, xs, t, params, held)
        if not u < 0:
            return False
        r = remainder(fns, xs, t, params, held=held)
        if not r.is_finite():
            return False
        c = flint.arb(r.upper()).max(flint.arb(0)) / 6
        return flint.arb(u) + c * flint.arb(t) ** 2 < 0

    if target is not None:
        return target if holds(target) else 0.0
    if holds(t_hi):
        return t_hi
    lo, hi = t_hi * 1e-4, t_hi
    if not holds(lo):
        return 0.0
    for _ in range(refine):
        mid = math.sqrt(lo * hi)
        lo, hi = (mid, hi) if holds(mid) else (lo, mid)
    return lo


def prove_period(fns, params, boxes, target, floor=None, max_depth=40, max_boxes=50_000, keep=5,
                 stop_at_first=False):
    """Depth first: every box of the union ``boxes`` certified for every period in (0, T_box],
    T_box >= ``floor``, split otherwise, or left undecided at the depth limit or the box budget.

    Each box is checked at ``floor`` (default ``target``); a box that holds there is then
    bisected up to ``target`` for its own period, and the certified T_max is the smallest of
    them (``target`` when ``floor == target``). Returns a dict of figures; "T_max" is 0 unless
    every box is proven. ``stop_at_first``: return at the first box left undecided (the rest of
    the stack counts as undecided): enough to learn that the target is not certified.
    """
    floor = target if floor is None else floor
    boxes = B._region(boxes)
    total = sum(B.volume(b) for b in boxes)
    stack = [(b, 0, B._scale(b, (0,))) for b in reversed(boxes)]
    proven = splits = undecided = 0
    proven_volume, t_min, worst, limiting = 0.0, target, [], None
    while stack:
        if proven + splits + undecided >= max_boxes:
            undecided += len(stack)
            worst += [b for b, _, _ in stack[-keep:]]
            break
        b, depth, scale = stack.pop()
        if box_period(fns, params, b, floor, target=floor) >= floor:
            t = floor if floor == target else max(floor, box_period(fns, params, b, target))
            proven += 1
            proven_volume += B.volume(b)
            if t < t_min:
                t_min, limiting = t, b
            continue
        if depth >= max_depth:
            undecided += 1
            if len(worst) < keep:
                worst.append(b)
            if stop_at_first:
                undecided += len(stack)
                break
            continue
        splits += 1
        stack.extend((c, depth + 1, scale) for c in B.split(b, scale, (0,)))
    done = undecided == 0
    return {
        "T_max": t_min if done else 0.0, "floor": floor, "target": target, "boxes_proven": proven,
        "boxes_undecided": undecided, "splits": splits, "proven_volume_fraction": proven_volume / total,
        "limiting_box": [list(x) for x in limiting] if limiting else None,
        "worst_undecided": [[list(x) for x in b] for b in worst[:keep]],
        "k1": params[0], "k2": params[1], "v_max": params[2], "omega_max": params[3],
    }


def certify_period(fns, params, boxes, t_hi=0.15, max_depth=60, max_boxes=50_000, target=None):
    """The certified T_max over the union of ``boxes`` for gains and limits ``params``
    = (k1, k2, v_max, omega_max). Returns a dict of figures.

    Without ``target``: the largest T_max the budget reaches (each box bisects its own period).
    With ``target``: whether T_max >= target (each box is checked at the target only, so
    ``t_hi`` is the target); the figures say which.
    """
    if target is not None:
        t_hi = target
    k1, k2, v_max, omega_max = params
    boxes = B._region(boxes)
    counter = itertools.count()
    heap = [(box_period(fns, params, b, t_hi, target), next(counter), b, 0, B._scale(b, (0,))) for b in boxes]
    heapq.heapify(heap)
    examined = splits = 0
    t_cert, leaf, reason = t_hi, None, "every box holds up to t_hi"
    while heap:
        t, _, b, depth, scale = heapq.heappop(heap)
        examined += 1
        if t >= t_hi:
            t_cert, reason = t_hi, "every box holds up to t_hi"
            break
        if depth >= max_depth or examined >= max_boxes:
            t_cert, leaf = t, b
            reason = "depth limit" if depth >= max_depth else "box budget"
            break
        splits += 1
        for ch in B.split(b, scale, (0,)):
            heapq.heappush(heap, (box_period(fns, params, ch, t_hi, target), next(counter), ch, depth + 1, scale))
    # falsification at the limiting box: the first s with hold_rate >= 0 at its centre
    t_seen = math.inf
    if leaf is not None:
        along = fns["along"] or _along()
        p = B.centre(leaf)
        for i in range(1, 201):
            s = max(t_cert, 1e-4) * (1 + 0.05 * i)
            y = along(*[flint.arb(x) for x in p], flint.arb(s), *params)[0]
            if y >= 0:
                t_seen = s
                break
    total = sum(B.volume(b) for b in boxes)
    below = [h for h in heap if h[0] < t_hi]
    return {
        "T_max": t_cert, "limited_by": reason, "boxes_examined": examined, "splits": splits,
        "boxes_left_below_t_hi": len(below),
        "volume_fraction_below_t_hi": sum(B.volume(h[2]) for h in below) / total if total else 0.0,
        "worst_left": sorted(([list(x) for x in h[2]], h[0]) for h in below)[:0] or
        [{"box": [list(x) for x in h[2]], "T": h[0]} for h in heapq.nsmallest(5, below)],
        "limiting_box": [list(x) for x in leaf] if leaf else None,
        "rate_turns_positive_at": t_seen if math.isfinite(t_seen) else None,
        "t_hi": t_hi, "k1": k1, "k2": k2, "v_max": v_max, "omega_max": omega_max,
    }
