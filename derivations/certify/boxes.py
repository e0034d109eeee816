"""Branch and bound over boxes with rigorous ball arithmetic (python-flint ``arb``).

A box is a tuple of closed intervals ``(lo, hi)``. A function to certify
takes one ``arb`` ball per coordinate and returns an ``arb`` ball containing
every value it takes on the box (``derivations.arb.lambdify_arb`` makes such
functions from the sympy derivations). Every box is

* proven: the ball is entirely below the bound;
* failed: a point of the box (its centre, or a random point) violates the
  inequality, evaluated rigorously at that point;
* split in two along its widest side (relative to the starting box), or
* undecided at the depth limit: neither proven nor shown false.

Nothing is dropped: the counts add up, and the proven volume is reported as
a fraction of the whole. Undecided is never counted as proven.
"""

import heapq
import itertools
import math
import random
from dataclasses import dataclass, field

import flint


def ball(lo, hi):
    """The arb ball containing the closed interval [lo, hi] (floats are exact in arb)."""
    if not lo <= hi:
        raise ValueError(f"an interval needs lo <= hi, got [{lo}, {hi}]")
    a = flint.arb(lo)
    return a if lo == hi else a.union(flint.arb(hi))


def balls(box):
    return [ball(lo, hi) for lo, hi in box]


def volume(box):
    return math.prod(hi - lo for lo, hi in box)


def split(box, scale, log=()):
    """The two halves of ``box`` across its widest side.

    Widths are measured relative to ``scale`` (the starting box's widths); a
    coordinate listed in ``log`` (positive, with 1/x or ratios in the
    function) is measured and halved on a log scale, so that boxes near its
    lower end are as fine relatively as the others.
    """
    def width(i):
        lo, hi = box[i]
        if scale[i] <= 0:
            return 0.0
        return math.log(hi / lo) / scale[i] if i in log else (hi - lo) / scale[i]

    return halves(box, max(range(len(box)), key=width), log)


def halves(box, i, log=()):
    """The two halves of ``box`` across side ``i`` (its geometric midpoint if ``i`` is in ``log``)."""
    lo, hi = box[i]
    mid = math.sqrt(lo * hi) if i in log else lo + (hi - lo) / 2
    left, right = list(box), list(box)
    left[i], right[i] = (lo, mid), (mid, hi)
    return tuple(left), tuple(right)


def centre(box):
    return tuple(lo + (hi - lo) / 2 for lo, hi in box)


@dataclass
class Outcome:
    """What a branch and bound established, with its figures."""

    proven: int = 0
    failed: int = 0
    undecided: int = 0
    splits: int = 0
    proven_volume: float = 0.0
    total_volume: float = 0.0
    #: A violating point per failed box (at most ``keep``), with the value there.
    violations: list = field(default_factory=list)
    #: The undecided boxes with the largest upper bounds (at most ``keep``).
    worst: list = field(default_factory=list)

    @property
    def status(self):
        """"certified" when every box is proven, "failed" when a violation was found, else "undecided"."""
        if self.failed:
            return "failed"
        return "certified" if self.undecided == 0 else "undecided"

    def figures(self):
        return {
            "boxes_proven": self.proven, "boxes_failed": self.failed, "boxes_undecided": self.undecided,
            "splits": self.splits,
            "proven_volume_fraction": self.proven_volume / self.total_volume if self.total_volume else 1.0,
            "violations": [{"point": list(p), "value": v} for p, v in self.violations],
            "worst_undecided": [{"box": [list(b) for b in box], "upper": u} for box, u in self.worst],
        }


def _value(fn, point):
    """fn at a point, as a ball (the point's coordinates are exact)."""
    return fn(*[flint.arb(c) for c in point])


def find_violation(fn, box, bound, samples, rng):
    """A point of ``box`` where fn >= bound holds rigorously, or None."""
    points = [centre(box)] + [tuple(rng.uniform(lo, hi) for lo, hi in box) for _ in range(samples)]
    for p in points:
        y = _value(fn, p)
        if y.is_finite() and y >= bound:
            return p, float(y.mid())
    return None


def _scale(box, log):
    for i in log:
        if not box[i][0] > 0:
            raise ValueError(f"coordinate {i} is split on a log scale and needs a lower end > 0, got {box[i][0]}")
    return [math.log(hi / lo) if i in log else hi - lo for i, (lo, hi) in enumerate(box)]


def _region(region):
    """A tuple of boxes from one box or a sequence of boxes."""
    region = list(region)
    if region and isinstance(region[0][0], (int, float)):
        region = [region]
    return [tuple((float(lo), float(hi)) for lo, hi in b) for b in region]


def prove_below(fn, region, bound=0.0, max_depth=40, samples=4, keep=5, seed=0, skip=None, log=(),
                stop_at_first=False, max_boxes=None):
    """Branch and bound for ``fn(x) < bound`` on every point of ``box``.

    Parameters
    ----------
    fn : callable
        One arb ball per coordinate -> an arb ball enclosing the values.
    region : sequence of boxes, or one box (a sequence of (lo, hi))
        The region of the claim: a union of boxes, each split on its own
        scale (their sides in ``log`` must be positive).
    bound : float
    max_depth : int
        Bisections along one path before a box is left undecided.
    samples : int
        Random points tried, besides the centre, for a violation in a box
        that reaches the depth limit.
    skip : callable, optional
        ``skip(balls) -> bool``: True if the box lies (rigorously) outside
        the region of the claim; such a box counts as proven.
    log : tuple of int
        Coordinates split on a log scale (see :func:`split`).
    stop_at_first : bool
        Return at the first failed or undecided box (the claim is then not
        certified; the counts cover what was examined).
    max_boxes : int, optional
        Examine at most this many boxes; the rest count as undecided.

    Returns
    -------
    Outcome
    """
    region = _region(region)
    out = Outcome(total_volume=sum(volume(b) for b in region))
    rng = random.Random(seed)
    stack = [(b, 0, _scale(b, log)) for b in reversed(region)]
    examined = 0
    while stack:
        if (stop_at_first and (out.failed or out.undecided)) or (max_boxes is not None and examined >= max_boxes):
            out.undecided += len(stack)
            break
        examined += 1
        b, depth, scale = stack.pop()
        xs = balls(b)
        if skip is not None and skip(xs):
            out.proven += 1
            out.proven_volume += volume(b)
            continue
        y = fn(*xs)
        if y < bound:
            out.proven += 1
            out.proven_volume += volume(b)
            continue
        violation = find_violation(fn, b, bound, 0 if depth < max_depth else samples, rng)
        if violation is not None:
            out.failed += 1
            if len(out.violations) < keep:
                out.violations.append(violation)
            continue
        if depth >= max_depth:
            out.undecided += 1
            upper = float(y.upper()) if y.is_finite() else math.inf
            out.worst.append((b, upper))
            out.worst = sorted(out.worst, key=lambda t: -t[1])[:keep]
            continue
        out.splits += 1
        stack.extend((c, depth + 1, scale) for c in split(b, scale, log))
    return out


def max_where_not_proven(fn, value, box, max_depth=40, rtol=1e-3, max_boxes=2_000_000, log=()):
    """A certified upper bound c on ``value`` over the points of ``box`` where ``fn < 0``
    is not proven: ``fn < 0`` holds at every point of ``box`` with ``value > c``.

    Best-first on the upper bound of ``value``. Returns ``(c, c_seen, outcome)``,
    ``c_seen`` the largest ``value`` at a point found with ``fn >= 0`` (so no level
    below ``c_seen`` has the property): the best level lies in [c_seen, c].
    """
    box = tuple((float(lo), float(hi)) for lo, hi in box)
    scale = _scale(box, log)
    out = Outcome(total_volume=volume(box))
    c_seen = -math.inf
    counter = itertools.count()

    def upper(b):
        u = value(*balls(b))
        return float(u.upper()) if u.is_finite() else math.inf

    heap = [(-upper(box), next(counter), box, 0)]
    c = -math.inf
    examined = 0
    while heap:
        neg_u, _, b, depth = heapq.heappop(heap)
        u = -neg_u
        if u <= c_seen + rtol * max(1.0, abs(c_seen)):
            c = max(c_seen, u)  # every box left has value <= u
            break
        examined += 1
        if fn(*balls(b)) < 0:
            out.proven += 1
            out.proven_volume += volume(b)
            continue
        # the centre, and the corner farthest from the origin (where a value such as V peaks)
        for p in (centre(b), tuple(hi if abs(hi) >= abs(lo) else lo for lo, hi in b)):
            y = _value(fn, p)
            if y.is_finite() and y >= 0:
                c_seen = max(c_seen, float(value(*[flint.arb(x) for x in p]).lower()))
                out.failed += 1
                break
        if depth >= max_depth or examined >= max_boxes:
            out.undecided += 1
            c = u  # the largest bound left
            break
        out.splits += 1
        for ch in split(b, scale, log):
            heapq.heappush(heap, (-upper(ch), next(counter), ch, depth + 1))
    else:
        c = c_seen
    return max(c, c_seen), c_seen, out


def max_bound(fn, box, rtol=1e-2, max_boxes=20_000, log=()):
    """Bounds on the largest value of ``fn`` over ``box``: ``(upper, seen, examined)``.

    Best first on the ball's upper end: ``upper`` is certified (no point of the box has a larger
    value), ``seen`` is ``fn`` at a point of the box (a box centre), so the maximum lies in
    [seen, upper]. Stops when they agree to ``rtol`` or after ``max_boxes`` boxes.
    """
    box = tuple((float(lo), float(hi)) for lo, hi in box)
    scale = _scale(box, log)
    counter = itertools.count()

    def upper(b):
        u = fn(*balls(b))
        return math.nextafter(float(u.upper()), math.inf) if u.is_finite() else math.inf

    seen = -math.inf
    heap = [(-upper(box), next(counter), box)]
    examined = 0
    while heap:
        u = -heap[0][0]
        if u <= seen + rtol * max(1.0, abs(seen)) or examined >= max_boxes:
            return max(u, seen), seen, examined
        _, _, b = heapq.heappop(heap)
        examined += 1
        y = _value(fn, centre(b))
        if y.is_finite():
            seen = max(seen, float(y.lower()))
        for ch in split(b, scale, log):
            heapq.heappush(heap, (-upper(ch), next(counter), ch))
    return seen, seen, examined
