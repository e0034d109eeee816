"""Certified sampling period of the loop that runs (claim 1).

Over the working box of errors (e, alpha, theta_e) and target speeds, with the
goal fixed, the commands of eq. (14) saturated by the common factor and held
for T, V of eq. (17) decreases over the sample if its rate along the held
flow, ``derivations.sampled.hold_rate``, is negative for every s in [0, T]
(the mean value theorem). For a box X of states and s in [0, T_hi]:

    hold_rate(X, s) in hold_rate_at_sample(X) + s * d/ds hold_rate(X, [0, T_hi])

(the mean value theorem in s; the first term is lambda times the closed-loop
V_dot of eq. 18, by the proven identities). So V decreases over every sample
of length T <= T_box = -max hold_rate_at_sample(X) / max d/ds hold_rate(X, .)
from every state of X. A best-first branch and bound splits the box with the
smallest T_box until the depth limit: the certified T_max is the smallest
T_box left, a bound that holds on the whole region.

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

PI = math.nextafter(math.pi, 4.0)  # above pi: the box covers (-pi, pi]


def functions():
    """The arb functions of the derivations: (rate at the sample, rate along the flow)."""
    from derivations import sampled as S
    from derivations.arb import lambdify_arb

    at_sample = lambdify_arb(S.hold_rate_args, [S.hold_rate_at_sample], "at_sample")
    along = lambdify_arb(S.hold_rate_args, [S.hold_rate], "along")
    return at_sample, along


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


def certify_period(fns, params, boxes, t_hi=0.1, max_depth=60, max_boxes=50_000):
    """The certified T_max over the union of ``boxes`` for gains and limits ``params``
    = (k1, k2, v_max, omega_max). Returns a dict of figures."""
    from derivations.arb import Dual

    at_sample, along = fns
    k1, k2, v_max, omega_max = params
    s_ball = Dual(B.ball(0.0, t_hi), [flint.arb(1)])

    def period(b):
        xs = B.balls(b)
        h0 = at_sample(*xs, 0.0, *params)[0]
        if not h0 < 0:
            return 0.0
        slope = along(*xs, s_ball, *params)[0]
        d = slope.d[0] if slope.d is not None else flint.arb(0)
        if not d.is_finite():
            return 0.0
        if d < 0 or d.upper() <= 0:
            return t_hi
        t = -flint.arb(h0.upper()) / flint.arb(d.upper())
        return min(t_hi, float(t.lower()))

    boxes = B._region(boxes)
    counter = itertools.count()
    heap = []
    for b in boxes:
        heap.append((period(b), next(counter), b, 0, B._scale(b, (0,))))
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
        for c in B.split(b, scale, (0,)):
            heapq.heappush(heap, (period(c), next(counter), c, depth + 1, scale))
    # falsification at the limiting box: the first s with hold_rate >= 0 at its centre
    t_seen = math.inf
    if leaf is not None:
        p = B.centre(leaf)
        for i in range(1, 201):
            s = t_cert * (1 + 0.05 * i)
            y = along(*[flint.arb(x) for x in p], flint.arb(s), *params)[0]
            if y >= 0:
                t_seen = s
                break
    return {
        "T_max": t_cert, "limited_by": reason, "boxes_examined": examined, "splits": splits,
        "limiting_box": [list(x) for x in leaf] if leaf else None,
        "rate_turns_positive_at": t_seen if math.isfinite(t_seen) else None,
        "k1": k1, "k2": k2, "v_max": v_max, "omega_max": omega_max,
    }
