"""Branching rules: which side of a box that is not proven to split.

:func:`.boxes.split` halves the widest side (relative to the starting box). A
bound's overestimate is not spread evenly over the sides, so the rules here
may choose the side by the bound itself:

* ``"widest"``: the widest side, as :func:`.boxes.split` (the reference);
* ``"lookahead"``: try the split across each side (of those within
  :data:`ASPECT` of the widest), score the halves with the cheaper bound
  without the mean value form, and keep the split that proves the most
  halves, then leaves the least positive bound; a half that score proves is
  proven, the others get the full bound when they are examined.

The choice decides only where a box is split; each half is then proven or
not by the same rigorous bound, the halves cover the box, and nothing is
dropped, so the certificate's soundness does not depend on the rule.
:func:`prove_below` is the generic branch and bound; :func:`prove_period` the
sampled-loop certificate of :func:`.sampled.prove_period` with a rule.

Measured at T = 0.02 s on the region outside N = {e < 0.2 m, |alpha| < 0.1 rad}
with the bound of :func:`.sampled.bracket_upper`: both rules certify it within
60,000 boxes, the lookahead with 44,955 boxes against 47,125 but at over three
times the CPU per box (book, verification chapter); the claims keep the widest
rule.
"""

import math

import flint

from . import boxes as B
from . import sampled as SC

RULES = ("widest", "lookahead")


#: The lookahead rule considers only sides at least this fraction as wide (relative) as the widest,
#: so that every side keeps being halved: a greedy choice alone can keep trimming one side while
#: the bound is held up by another.
ASPECT = 1 / 8


def choose(box, scale, upper, rule="lookahead", log=()):
    """``(left, right, u_left, u_right)``: the halves of ``box`` under ``rule`` and, when the rule
    computed them, the upper bounds ``upper(half)`` (else None).

    Lookahead: among the sides within :data:`ASPECT` of the widest, the split that proves the
    most halves, then leaves the least positive bound (the sum over the halves of
    max(upper, 0)), then the widest side.
    """
    if rule == "widest":
        left, right = B.split(box, scale, log)
        return left, right, None, None
    if rule != "lookahead":
        raise ValueError(f"rule must be one of {RULES}, got {rule!r}")

    def width(i):
        lo, hi = box[i]
        if not scale[i] > 0:
            return 0.0
        return math.log(hi / lo) / scale[i] if i in log else (hi - lo) / scale[i]

    widths = [width(i) for i in range(len(box))]
    widest = max(widths)
    best = None
    for i, (lo, hi) in enumerate(box):
        if not (widths[i] > 0 and widths[i] >= ASPECT * widest):
            continue
        left, right = B.halves(box, i, log)
        if not lo < left[i][1] < hi:  # the side is as fine as floats go
            continue
        ul, ur = upper(left), upper(right)
        score = ((ul >= 0) + (ur >= 0), max(ul, 0.0) + max(ur, 0.0), -widths[i])
        if best is None or score < best[0]:
            best = (score, left, right, ul, ur)
    if best is None:
        left, right = B.split(box, scale, log)
        return left, right, None, None
    return best[1], best[2], best[3], best[4]


def prove_below(fn, region, bound=0.0, rule="lookahead", max_depth=40, max_boxes=None, log=(), keep=5):
    """Depth-first branch and bound for ``fn(x) < bound`` on every point of ``region`` (one box or
    a union), splitting by ``rule``; ``fn`` takes one arb ball per side and returns a ball.

    Every box is proven (the ball is below ``bound``), split, or left undecided at the depth limit
    or the box budget; a box whose centre violates the inequality rigorously counts as failed,
    with the point. Returns a :class:`.boxes.Outcome`.
    """
    region = B._region(region)
    out = B.Outcome(total_volume=sum(B.volume(b) for b in region))

    def upper(b):
        return SC.upper_end(fn(*B.balls(b)))

    stack = [(b, 0, B._scale(b, log), None) for b in reversed(region)]
    examined = 0
    while stack:
        if max_boxes is not None and examined >= max_boxes:
            out.undecided += len(stack)
            break
        b, depth, scale, u = stack.pop()
        examined += 1
        if u is None:
            u = upper(b)
        if u < bound:
            out.proven += 1
            out.proven_volume += B.volume(b)
            continue
        c = B.centre(b)
        y = fn(*[flint.arb(x) for x in c])
        if y.is_finite() and y >= bound:
            out.failed += 1
            if len(out.violations) < keep:
                out.violations.append((c, float(y.mid())))
            continue
        if depth >= max_depth:
            out.undecided += 1
            out.worst = sorted(out.worst + [(b, u)], key=lambda t: -t[1])[:keep]
            continue
        out.splits += 1
        left, right, ul, ur = choose(b, scale, upper, rule, log)
        stack.extend(((left, depth + 1, scale, ul), (right, depth + 1, scale, ur)))
    return out


MEAN_VALUE = SC.MEAN_VALUE


def period_bound(fns, params, b, t, mean_value="mostly negative"):
    """An upper bound, over the box ``b`` of (e, alpha, theta_e, v_t), of h0 + t/2 h1 + t^2/6 max(h2, 0),
    which bounds (V(k+1) - V(k)) / t above (with ``mean_value="mostly negative"`` the bound of
    :func:`.sampled.box_period`, as a number: the box is proven at period t exactly when it is
    negative); inf where it is not finite. h0 + t/2 h1 is bounded by :func:`.sampled.bracket_upper`
    (``mean_value`` says when it adds the mean value form), so the bound is rigorous."""
    xs = B.balls(b)
    params = tuple(params)
    held = SC.held_commands(fns, xs, params)
    u = SC.bracket_upper(fns, xs, t, params, held, mean_value)
    if not math.isfinite(u):
        return math.inf
    r = SC.remainder(fns, xs, t, params, held=held)
    if not r.is_finite():
        return math.inf
    c = flint.arb(r.upper()).max(flint.arb(0)) / 6
    return SC.upper_end(flint.arb(u) + c * flint.arb(t) ** 2)


def prove_period(fns, params, boxes, target, rule="lookahead", max_depth=40, max_boxes=50_000, keep=5,
                 mean_value="mostly negative"):
    """The sampled-loop certificate at the period ``target`` (:func:`.sampled.prove_period` with
    ``floor = target``), splitting by ``rule``: every box of the union ``boxes`` proven (V(k+1) <
    V(k) from each of its states for every period in (0, target]), split, or left undecided at
    the depth limit or the box budget. Returns the same figures ("T_max" is ``target`` when
    every box is proven, else 0)."""
    boxes = B._region(boxes)
    total = sum(B.volume(b) for b in boxes)
    upper = lambda b: period_bound(fns, params, b, target, mean_value)
    # the lookahead scores the halves with the bound without the mean value form (a tenth of the
    # cost); a half it proves is proven, the others get the full bound when they are examined
    cheap = lambda b: period_bound(fns, params, b, target, "never")
    stack = [(b, 0, B._scale(b, (0,)), None) for b in reversed(boxes)]
    proven = splits = undecided = 0
    proven_volume, worst = 0.0, []
    while stack:
        if proven + splits + undecided >= max_boxes:
            undecided += len(stack)
            worst += [b for b, _, _, _ in stack[-keep:]]
            break
        b, depth, scale, u = stack.pop()
        if u is None or not u < 0:
            u = upper(b)
        if u < 0:
            proven += 1
            proven_volume += B.volume(b)
            continue
        if depth >= max_depth:
            undecided += 1
            if len(worst) < keep:
                worst.append(b)
            continue
        splits += 1
        left, right, ul, ur = choose(b, scale, cheap, rule, (0,))
        stack.extend(((left, depth + 1, scale, ul), (right, depth + 1, scale, ur)))
    done = undecided == 0
    return {
        "T_max": target if done else 0.0, "target": target, "rule": rule, "mean_value": mean_value,
        "boxes_proven": proven,
        "boxes_undecided": undecided, "splits": splits, "proven_volume_fraction": proven_volume / total,
        "worst_undecided": [[list(x) for x in b] for b in worst[:keep]],
        "k1": params[0], "k2": params[1], "v_max": params[2], "omega_max": params[3],
    }
