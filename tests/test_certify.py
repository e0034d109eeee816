"""The certifier: ball arithmetic of the derivations, branch and bound, and the derivations' cache.

Soundness: true inequalities come back certified, false ones never do and come
with a violating point; every enclosure contains the values it encloses.
"""

import math
import pickle

import flint
import mpmath
import numpy as np
import pytest
import sympy as sp
from conftest import examples
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from derivations import cache
from derivations import sampled as S
from derivations.arb import Dual, lambdify_arb
from derivations.certify import boxes as B
from derivations.certify import sampled as SC
from derivations.certify.enclose import tight

x, y = sp.symbols("x y", real=True)


def _contains(ball, value):
    return ball.contains(flint.arb(float(value))) or abs(float(ball.mid()) - value) <= float(ball.rad()) + 1e-12


# ------------------------------------------------------------------ true inequalities are certified
def test_sin_below_x_is_certified():
    """sin(x) <= x on [0, 3]: as sinc(x) <= 1 (equality at 0, so with 1e-12 to spare), and as
    sin(x) < x directly away from 0 (where x - sin x >= x^3 / 6 - x^5 / 120 leaves a margin)."""
    f = lambdify_arb([x], [sp.sinc(x) - 1 - sp.Float("1e-12")])
    out = B.prove_below(lambda a: f(a)[0], [(0.0, 3.0)], max_depth=60)
    assert out.status == "certified"
    assert out.proven_volume == pytest.approx(3.0)
    assert out.undecided == out.failed == 0
    g = lambdify_arb([x], [sp.sin(x) - x])
    assert B.prove_below(lambda a: g(a)[0], [(0.1, 3.0)], max_depth=60).status == "certified"


def test_square_is_certified_nonnegative_in_two_dimensions():
    f = lambdify_arb([x, y], [2 * x * y - x ** 2 - y ** 2 - sp.Rational(1, 20)])
    out = B.prove_below(lambda a, b: f(a, b)[0], [(-1.0, 1.0), (-1.0, 1.0)], max_depth=40)
    assert out.status == "certified"


def test_a_union_of_boxes_is_covered_whole():
    f = lambdify_arb([x], [x - 10])
    out = B.prove_below(lambda a: f(a)[0], [[(0.0, 1.0)], [(2.0, 4.0)]])
    assert out.status == "certified" and out.total_volume == pytest.approx(3.0)


# ------------------------------------------------------------------ false ones never are
@settings(max_examples=examples(40))
@given(lo=st.floats(-6, 6), width=st.floats(1e-3, 6), where=st.floats(0, 1), margin=st.floats(0, 0.5))
def test_a_false_inequality_is_never_certified(lo, width, where, margin):
    hi = lo + width
    x0 = lo + where * width
    c = math.sin(x0) - margin  # sin(x0) >= c: "sin(x) < c on [lo, hi]" is false at x0
    f = lambdify_arb([x], [sp.sin(x) - sp.Float(repr(c), 30)])
    out = B.prove_below(lambda a: f(a)[0], [(lo, hi)], max_depth=30, stop_at_first=True)
    assert out.status != "certified"
    for point, _ in out.violations:  # each reported violation is real
        assert lo <= point[0] <= hi
        assert mpmath.sin(mpmath.mpf(point[0])) - mpmath.mpf(c) >= 0


@settings(max_examples=examples(30))
@given(a=st.floats(-2, 2), b=st.floats(-2, 2), w=st.floats(0.01, 1), margin=st.floats(0, 0.1))
def test_a_false_inequality_in_two_dimensions_comes_with_a_violating_point(a, b, w, margin):
    box = [(a, a + w), (b, b + w)]
    c = max(x0 * y0 for x0 in (a, a + w) for y0 in (b, b + w)) - margin  # x y reaches c at a corner
    f = lambdify_arb([x, y], [x * y - sp.Float(repr(c), 30)])
    out = B.prove_below(lambda p, q: f(p, q)[0], box, max_depth=14, samples=16)
    assert out.status in ("failed", "undecided")
    if margin >= 0.05 * w:
        # the violating corner region then holds the centre of the depth-limit box at that corner
        # (its legs margin / |y0|, margin / |x0| exceed twice the distance to that centre)
        assert out.status == "failed" and out.violations
    for (px, py), _ in out.violations:
        assert mpmath.mpf(px) * mpmath.mpf(py) >= mpmath.mpf(c)


def test_undecided_is_not_certified():
    # x^2 < 0 near 0 is false only at 0: the centre is never exactly a violation at odd depths
    f = lambdify_arb([x], [x ** 2 - sp.Float("1e-30")])
    out = B.prove_below(lambda a: f(a)[0], [(-1.0, 2.0)], max_depth=8, samples=0)
    assert out.status != "certified"
    assert out.undecided + out.failed >= 1


# ------------------------------------------------------------------ the enclosures contain the values
def test_refuses_what_it_cannot_bound():
    with pytest.raises(NotImplementedError):
        lambdify_arb([x], [sp.Piecewise((x, x > 0), (0, True))])
    with pytest.raises(ValueError, match="not arguments"):
        lambdify_arb([x], [x + y])


def test_division_by_a_ball_around_zero_is_not_finite():
    f = lambdify_arb([x], [1 / x])
    assert not f(B.ball(-1.0, 1.0))[0].is_finite()
    out = B.prove_below(lambda a: f(a)[0], [(-1.0, 1.0)], bound=1e9, max_depth=6, samples=0)
    assert out.status != "certified"


_ARGS = S.hold_rate_args
_NUMERIC = sp.lambdify(_ARGS, S.hold_rate, "mpmath")
_RATE = lambdify_arb(_ARGS, [S.hold_rate])


@settings(max_examples=examples(40))
@given(e=st.floats(0.1, 10), al=st.floats(-3.1, 3.1), th=st.floats(-3.1, 3.1), vt=st.floats(0, 2),
       s=st.floats(0, 0.04), w=st.floats(1e-4, 0.2), where=st.lists(st.floats(0, 1), min_size=5, max_size=5))
def test_the_rate_of_V_on_a_box_contains_its_values(e, al, th, vt, s, w, where):
    """The derived rate of V along the held flow, on balls, contains its value (mpmath, 50 digits) at
    points of the box; and the gradient enclosure contains the gradient there."""
    lo = [e, al, th, vt, s]
    hi = [e + w, al + w, th + w, vt + w, s + w / 10]
    point = [l + t * (h - l) for l, h, t in zip(lo, hi, where)]
    params = (1.5, 6.0, 1.0, 1.5)
    ball = _RATE(*[B.ball(l, h) for l, h in zip(lo, hi)], *params)[0]
    with mpmath.workdps(50):
        value = _NUMERIC(*[mpmath.mpf(p) for p in point], *params)
    assert ball.is_finite()
    assert float(ball.lower()) <= float(value) <= float(ball.upper())
    g = tight(_RATE, 5, params)
    enclosure = g(*[B.ball(l, h) for l, h in zip(lo, hi)])
    assert float(enclosure.lower()) <= float(value) <= float(enclosure.upper())


def test_the_rate_at_the_sample_is_the_closed_loop_identity_times_lambda():
    """hold_rate at s = 0 equals lambda times eq. (18): the form the certificate evaluates."""
    f = sp.lambdify(_ARGS, S.hold_rate, "numpy")
    g = sp.lambdify(_ARGS, S.hold_rate_at_sample, "numpy")
    rng = np.random.default_rng(5)
    pts = [rng.uniform(0.05, 10, 500), rng.uniform(-3, 3, 500), rng.uniform(-3, 3, 500), rng.uniform(0, 2, 500)]
    np.testing.assert_allclose(f(*pts, 0.0, 1.5, 6.0, 1.0, 1.5), g(*pts, 0.0, 1.5, 6.0, 1.0, 1.5), rtol=1e-12,
                               atol=1e-12)


@settings(max_examples=examples(60))
@given(lo=st.floats(-3, 3), w=st.floats(0, 3), k=st.integers(0, 5))
def test_powers_max_abs_sinc_contain_their_values(lo, w, k):
    f = lambdify_arb([x], [x ** k, sp.Max(x, sp.Rational(1, 3)), sp.Abs(x), sp.sinc(x), sp.sqrt(x ** 2 + 1)])
    ball = B.ball(lo, lo + w)
    outs = f(ball)
    d = Dual(ball, [flint.arb(1)])
    douts = f(d)
    for t in np.linspace(lo, lo + w, 7):
        exact = [t ** k, max(t, 1 / 3), abs(t), np.sinc(t / np.pi), math.sqrt(t * t + 1)]
        slope = [k * t ** (k - 1) if k else 0.0, 1.0 if t > 1 / 3 else 0.0, math.copysign(1, t),
                 (math.cos(t) - math.sin(t) / t) / t if t != 0 else 0.0, t / math.sqrt(t * t + 1)]
        for o, do, v, dv in zip(outs, douts, exact, slope):
            assert float(o.lower()) - 1e-12 <= v <= float(o.upper()) + 1e-12
            if isinstance(do, Dual):  # x**0 is the constant 1
                assert float(do.v.lower()) - 1e-12 <= v <= float(do.v.upper()) + 1e-12
                assert float(do.d[0].lower()) - 1e-9 <= dv <= float(do.d[0].upper()) + 1e-9
    if k % 2 == 0:  # an even power is bounded below by 0 up to the radius's rounding (30-bit)
        assert float(outs[0].lower()) >= -1e-8 * max(1.0, float(outs[0].upper()))


def test_the_period_certificate_is_sound_on_a_small_region():
    """Where the certificate gives T_max > 0, sampled states of the region never increase V over a
    sample of T_max (the exact flow, evaluated in floating point)."""
    fns = SC.functions()
    region = [[(1.0, 2.0), (0.3, 0.6), (-0.5, 0.5), (0.0, 1.0)]]
    cert = SC.prove_period(fns, (1.5, 6.0, 1.0, 1.5), region, 0.04, max_boxes=3000)
    assert cert["T_max"] == 0.04 and cert["boxes_undecided"] == 0
    assert cert["proven_volume_fraction"] == pytest.approx(1.0)
    best = SC.certify_period(fns, (1.5, 6.0, 1.0, 1.5), [[(1.0, 1.2), (0.3, 0.4), (-0.5, -0.4), (0.5, 0.6)]],
                             t_hi=0.15, max_boxes=20)
    assert best["T_max"] > 0
    V1 = sp.lambdify(_ARGS, S.V_moved, "numpy")
    rng = np.random.default_rng(1)
    n = 20000
    e, al, th, vt = (rng.uniform(lo, hi, n) for lo, hi in region[0])
    V0 = 0.5 * (e ** 2 + al ** 2 + th ** 2)
    for T in (cert["T_max"], cert["T_max"] / 2):
        assert np.all(V1(e, al, th, vt, T, 1.5, 6.0, 1.0, 1.5) < V0)


# ------------------------------------------------------------------ the derivations' cache
def test_cache_computes_once_and_reads_back(tmp_path, monkeypatch):
    monkeypatch.setenv("INTERCEPTION_CACHE", str(tmp_path))
    monkeypatch.delenv("INTERCEPTION_NO_CACHE", raising=False)
    calls = []

    def compute():
        calls.append(1)
        return sp.sin(x) ** 2 + sp.Symbol("q", positive=True)

    first = cache.cached("test.value", compute)
    second = cache.cached("test.value", compute)
    assert first == second and len(calls) == 1
    assert second.free_symbols == first.free_symbols  # assumptions survive the pickle
    path = cache.folder() / "test.value.pickle"
    assert path.exists() and pickle.loads(path.read_bytes()) == first


def test_cache_is_invalidated_by_the_sources(tmp_path, monkeypatch):
    monkeypatch.setenv("INTERCEPTION_CACHE", str(tmp_path))
    before = cache.folder()
    monkeypatch.setattr(cache, "source_hash", lambda: "0" * 64)
    assert cache.folder() != before
    calls = []
    cache.cached("test.other", lambda: calls.append(1) or 1)
    assert calls == [1]


def test_cache_off_and_unreadable_entries(tmp_path, monkeypatch):
    monkeypatch.setenv("INTERCEPTION_CACHE", str(tmp_path))
    monkeypatch.setenv("INTERCEPTION_NO_CACHE", "1")
    calls = []
    for _ in range(2):
        cache.cached("test.off", lambda: calls.append(1) or 2)
    assert len(calls) == 2 and not (cache.folder() / "test.off.pickle").exists()
    monkeypatch.delenv("INTERCEPTION_NO_CACHE")
    (cache.folder()).mkdir(parents=True, exist_ok=True)
    (cache.folder() / "test.bad.pickle").write_bytes(b"not a pickle")
    assert cache.cached("test.bad", lambda: 3) == 3


# ------------------------------------------------------------------ the Taylor form of the period certificate
def test_the_derivatives_along_the_held_flow_are_those_of_the_rate():
    """rate_d1 and rate_d2 at the errors after s (held commands) are d/ds and d^2/ds^2 of hold_rate
    (central differences of the exact flow, mpmath at 40 digits)."""
    h = sp.lambdify(_ARGS, S.hold_rate, "mpmath")
    moved = sp.lambdify(_ARGS, list(S.moved_and_held), "mpmath")
    d1 = sp.lambdify(S.rate_args, S.rate_d1, "mpmath")
    d2 = sp.lambdify(S.rate_args, S.rate_d2, "mpmath")
    params = (1.5, 6.0, 1.0, 1.5)
    rng = np.random.default_rng(4)
    with mpmath.workdps(40):
        for _ in range(20):
            p = [mpmath.mpf(rng.uniform(0.3, 5)), mpmath.mpf(rng.uniform(-3, 3)), mpmath.mpf(rng.uniform(-3, 3)),
                 mpmath.mpf(rng.uniform(0, 2))]
            s0, ds = mpmath.mpf(rng.uniform(0, 0.05)), mpmath.mpf("1e-10")
            at = lambda s: h(*p, s, *params)
            x = moved(*p, s0, *params)
            fd1 = (at(s0 + ds) - at(s0 - ds)) / (2 * ds)
            fd2 = (at(s0 + ds) - 2 * at(s0) + at(s0 - ds)) / ds ** 2
            assert abs(d1(*x) - fd1) <= 1e-8 * (1 + abs(fd1))
            assert abs(d2(*x) - fd2) <= 1e-6 * (1 + abs(fd2))


_HELD = sp.lambdify(_ARGS, [S.held["v"], S.held["omega"]], "math")
_REACH = lambdify_arb(S.reach_args, list(S.reach))
_MOVED = sp.lambdify(_ARGS, list(S.moved_and_held), "mpmath")


@settings(max_examples=examples(40))
@given(e=st.floats(0.05, 10), al=st.floats(-3.1, 3.1), th=st.floats(-3.1, 3.1), vt=st.floats(0, 2),
       t=st.floats(1e-4, 0.15), frac=st.floats(0, 1))
def test_the_errors_after_a_sample_lie_within_the_reach(e, al, th, vt, t, frac):
    """The a priori enclosure of the errors within t of the sample contains the exact flow's errors."""
    params = (1.5, 6.0, 1.0, 1.5)
    held = _HELD(e, al, th, vt, 0.0, *params)
    reach = _REACH(e, *held, t)
    assume(all(r.is_finite() for r in reach))
    with mpmath.workdps(30):
        after = _MOVED(e, al, th, vt, frac * t, *params)[:3]
    for x0, x1, r in zip((e, al, th), after, reach):
        assert abs(float(x1) - x0) <= float(r.upper()) + 1e-12


def test_products_and_reciprocals_of_wide_balls_keep_their_signs():
    """The endpoint product of positive balls stays positive (arb's midpoint-radius one does not)."""
    a, b, c = B.ball(76.0, 225.0), B.ball(0.5, 0.85), B.ball(2.9, 4.5)
    f = lambdify_arb([x, y, sp.Symbol("z")], [x * y * sp.Symbol("z"), 1 / x, -x * y])
    prod, inv, neg = f(a, b, c)
    assert prod.lower() > 0 and float(prod.lower()) <= 76 * 0.5 * 2.9 and float(prod.upper()) >= 225 * 0.85 * 4.5
    assert float(inv.lower()) <= 1 / 225 and float(inv.upper()) >= 1 / 76 and inv.lower() > 0
    assert neg.upper() < 0


def test_the_factored_first_derivative_is_the_composed_one():
    """h'(0) as a quadratic form in the commands equals rate_d1 under the held commands (both
    residuals simplify to zero, and the two agree at random states)."""
    assert S.rate_d1_quadratic_residual == 0
    assert S.inner_form_residual == 0
    f = sp.lambdify(_ARGS, S.hold_rate_d1_factored, "numpy")
    g = sp.lambdify(_ARGS, S.hold_rate_d1_at_sample, "numpy")
    rng = np.random.default_rng(6)
    pts = [rng.uniform(0.05, 10, 500), rng.uniform(-3, 3, 500), rng.uniform(-3, 3, 500), rng.uniform(0, 2, 500)]
    np.testing.assert_allclose(f(*pts, 0.0, 1.5, 6.0, 1.0, 1.5), g(*pts, 0.0, 1.5, 6.0, 1.0, 1.5), rtol=1e-10,
                               atol=1e-10)


_FNS = None


def _fns():
    global _FNS
    if _FNS is None:
        _FNS = SC.functions()
    return _FNS


@settings(max_examples=examples(40))
@given(e=st.floats(0.06, 3), al=st.floats(-3.0, 3.0), th=st.floats(-3.0, 3.0), vt=st.floats(0, 1.9),
       w=st.floats(1e-4, 0.1), t=st.floats(1e-3, 0.15), frac=st.floats(0, 1),
       where=st.lists(st.floats(0, 1), min_size=4, max_size=4))
def test_the_picard_refined_enclosure_contains_the_flow_from_every_state_of_the_box(e, al, th, vt, w, t, frac,
                                                                                     where):
    """``reachable`` (the crude reach tightened by Picard's operator) contains the exact flow's errors
    at every time within t from a state drawn in the box, under that state's own held commands; and
    it is never wider than the crude reach."""
    params = (1.5, 6.0, 1.0, 1.5)
    box = [(e, e + w), (al, al + w), (th, th + w), (vt, vt + w)]
    xs = B.balls(box)
    fns = _fns()
    held = [h.intersection(flint.arb(0, m)) for h, m in zip(fns["held"](*xs, 0.0, *params), params[2:4])]
    moved = SC.reachable(fns, xs, held, t)
    crude = SC.reachable(fns, xs, held, t, picard=0)
    assume(moved is not None)
    for m, c in zip(moved, crude):
        assert float(m.rad()) <= float(c.rad()) + 1e-15
    p = [lo + f * (hi - lo) for (lo, hi), f in zip(box, where)]
    with mpmath.workdps(30):
        after = _MOVED(*p, frac * t, *params)[:3]
    for x1, m in zip(after, moved):
        assert float(m.lower()) - 1e-12 <= float(x1) <= float(m.upper()) + 1e-12


def test_picard_decides_the_box_the_crude_reach_left_undecided():
    """The box near N = {e < 0.2, |alpha| < 0.1} where the crude reach bounded h2 by about 417 (so
    T = 0.04 was not certified, while V falls there at -0.14 per second): the refined enclosure
    certifies it, and the exact flow from its centre does decrease V."""
    box = [(0.21037947637901383, 0.21395765429641636), (0.0, 0.024543692606170262),
           (0.3926990816987242, 0.4172427743048944), (1.9921875, 2.0)]
    fns, params = _fns(), (1.5, 6.0, 1.0, 1.5)
    xs = B.balls(box)
    crude = SC.remainder(fns, xs, 0.04, params, picard=0)
    refined = SC.remainder(fns, xs, 0.04, params)
    assert float(refined.upper()) < float(crude.upper()) / 4
    assert SC.box_period(fns, params, box, 0.04, target=0.04) == 0.04
    V1 = sp.lambdify(_ARGS, S.V_moved, "numpy")
    c = B.centre(box)
    assert V1(*c, 0.04, *params) < 0.5 * (c[0] ** 2 + c[1] ** 2 + c[2] ** 2)


# ------------------------------------------------------------------ branching rules
from derivations.certify import branching as BR  # noqa: E402


@pytest.mark.parametrize("rule", BR.RULES)
def test_each_branching_rule_certifies_true_inequalities(rule):
    """sin(x) < x on [0.1, 3] and 2 x y - x^2 - y^2 < 1/20 on [-1, 1]^2, whatever side is split."""
    g = lambdify_arb([x], [sp.sin(x) - x])
    out = BR.prove_below(lambda a: g(a)[0], [(0.1, 3.0)], rule=rule, max_depth=60)
    assert out.status == "certified" and out.proven_volume == pytest.approx(2.9)
    f = lambdify_arb([x, y], [2 * x * y - x ** 2 - y ** 2 - sp.Rational(1, 20)])
    out = BR.prove_below(lambda a, b: f(a, b)[0], [(-1.0, 1.0), (-1.0, 1.0)], rule=rule, max_depth=40)
    assert out.status == "certified" and out.proven_volume == pytest.approx(4.0)
    assert out.proven + out.splits == 2 * out.splits + 1  # a binary tree: every box is proven or split


@settings(max_examples=examples(30))
@given(a=st.floats(-2, 2), b=st.floats(-2, 2), w=st.floats(0.01, 1), margin=st.floats(0, 0.1),
       k=st.floats(0.1, 10))
def test_lookahead_never_certifies_a_false_inequality_and_its_violations_are_real(a, b, w, margin, k):
    """x y + k (y - b)^2 / w < c on a box where x y reaches c at a corner (anisotropic, so the rule
    prefers some sides): never certified, and each reported violating point is one."""
    box = [(a, a + w), (b, b + w)]
    corner = max(((x0, y0) for x0 in (a, a + w) for y0 in (b, b + w)),
                 key=lambda p: p[0] * p[1] + k * (p[1] - b) ** 2 / w)
    c = corner[0] * corner[1] + k * (corner[1] - b) ** 2 / w - margin
    expr = x * y + sp.Float(repr(k), 30) * (y - sp.Float(repr(b), 30)) ** 2 / sp.Float(repr(w), 30)
    f = lambdify_arb([x, y], [expr - sp.Float(repr(c), 30)])
    out = BR.prove_below(lambda p, q: f(p, q)[0], box, rule="lookahead", max_depth=14)
    assert out.status in ("failed", "undecided")
    for (px, py), _ in out.violations:
        value = mpmath.mpf(px) * mpmath.mpf(py) + mpmath.mpf(k) * (mpmath.mpf(py) - mpmath.mpf(b)) ** 2 / mpmath.mpf(w)
        assert value >= mpmath.mpf(c)


def test_the_widest_rule_is_the_period_certificate_box_for_box():
    """``branching.prove_period`` with the widest rule examines the same boxes as
    ``sampled.prove_period`` and decides each alike (its bound is negative exactly where
    ``box_period`` holds): the same counts and proven volume, at the budget and below it."""
    fns, params = _fns(), (1.5, 6.0, 1.0, 1.5)
    region = SC.region(0.05, 15.0, 2.0, (0.2, 0.1))
    for boxes, n in ((region, 600), ([[(1.0, 2.0), (0.3, 0.6), (-0.5, 0.5), (0.0, 1.0)]], 3000)):
        a = SC.prove_period(fns, params, boxes, 0.04, max_boxes=n, max_depth=32)
        b = BR.prove_period(fns, params, boxes, 0.04, rule="widest", max_boxes=n, max_depth=32)
        for k in ("T_max", "boxes_proven", "boxes_undecided", "splits", "proven_volume_fraction"):
            assert a[k] == b[k], k


@settings(max_examples=examples(20), deadline=None)
@given(e=st.floats(0.05, 3), al=st.floats(-3.1, 3.1), th=st.floats(-3.1, 3.1), vt=st.floats(0, 2),
       w=st.floats(1e-3, 0.2), t=st.sampled_from((0.02, 0.04, 0.08)))
def test_the_period_bound_is_negative_exactly_where_the_box_is_proven(e, al, th, vt, w, t):
    fns, params = _fns(), (1.5, 6.0, 1.0, 1.5)
    box = [(e, e * (1 + w)), (al, al + w), (th, th + w), (vt, vt + w)]
    assert (BR.period_bound(fns, params, box, t) < 0) == (SC.box_period(fns, params, box, t, target=t) == t)


def test_the_lookahead_period_certificate_is_sound():
    """Where the lookahead rule certifies a period, sampled states of the region never increase V
    over it (the exact flow in floating point); at a period where V does grow from a state of a
    box (inside the smaller N: e = 0.05 m, alpha = 0.027, T = 0.08 s), it certifies nothing."""
    fns, params = _fns(), (1.5, 6.0, 1.0, 1.5)
    region = [[(1.0, 2.0), (0.3, 0.6), (-0.5, 0.5), (0.0, 1.0)]]
    cert = BR.prove_period(fns, params, region, 0.04, max_boxes=3000)
    assert cert["T_max"] == 0.04 and cert["boxes_undecided"] == 0
    assert cert["proven_volume_fraction"] == pytest.approx(1.0)
    V1 = sp.lambdify(_ARGS, S.V_moved, "numpy")
    rng = np.random.default_rng(2)
    n = 20000
    e, al, th, vt = (rng.uniform(lo, hi, n) for lo, hi in region[0])
    V0 = 0.5 * (e ** 2 + al ** 2 + th ** 2)
    assert np.all(V1(e, al, th, vt, 0.04, *params) < V0)
    # a state where V grows over 0.08 s, and a small box around it
    rng = np.random.default_rng(3)
    e, al, th, vt = (rng.uniform(lo, hi, n) for lo, hi in ((0.05, 0.07), (0.0, 0.05), (-3.1, 3.1), (0.0, 2.0)))
    grew = V1(e, al, th, vt, 0.08, *params) > 0.5 * (e ** 2 + al ** 2 + th ** 2) * (1 + 1e-12)
    assert np.any(grew)
    i = int(np.argmax(grew))
    p = (e[i], al[i], th[i], vt[i])
    box = [(p[0], p[0] * 1.01), (p[1], p[1] + 0.01), (p[2], p[2] + 0.01), (p[3], min(p[3] + 0.01, 2.0))]
    out = BR.prove_period(fns, params, [box], 0.08, max_boxes=400, max_depth=12)
    assert out["T_max"] == 0.0 and out["boxes_undecided"] >= 1


# ------------------------------------------------------------------ the bracket over the common factor
_BRACKET = sp.lambdify(_ARGS, S.hold_rate_at_sample + S.s / 2 * S.hold_rate_d1_at_sample, "numpy")


def test_the_reduced_bracket_times_lambda_is_h0_plus_half_t_h1():
    """lambda * bracket_reduced at the held commands = h0 + s/2 h1 (the residual is zero, and the
    two agree at random states with h1 in its composed form, rate_d1 under the held commands)."""
    assert S.bracket_reduced_residual == 0
    reduced = S.saturation * S.bracket_reduced.subs({S.v_h: S.held["v"], S.omega_h: S.held["omega"]},
                                                    simultaneous=True)
    f = sp.lambdify(_ARGS, reduced, "numpy")
    rng = np.random.default_rng(8)
    pts = [rng.uniform(0.05, 10, 500), rng.uniform(-3, 3, 500), rng.uniform(-3, 3, 500), rng.uniform(0, 2, 500),
           rng.uniform(0, 1, 500)]
    np.testing.assert_allclose(f(*pts, 1.5, 6.0, 1.0, 1.5), _BRACKET(*pts, 1.5, 6.0, 1.0, 1.5), rtol=1e-10,
                               atol=1e-12)


@settings(max_examples=examples(40), deadline=None)
@given(e=st.floats(0.05, 3), al=st.floats(-3.1, 3.0), th=st.floats(-3.1, 3.0), vt=st.floats(0, 1.8),
       w=st.floats(1e-3, 0.3), t=st.floats(0.005, 2.0), mean_value=st.sampled_from(SC.MEAN_VALUE),
       where=st.lists(st.lists(st.floats(0, 1), min_size=4, max_size=4), min_size=8, max_size=8))
def test_the_bracket_bound_is_above_its_values_on_the_box(e, al, th, vt, w, t, mean_value, where):
    """``bracket_upper`` (the least of the natural, the reduced and the mean value forms) is at least
    h0 + t/2 h1 at points of the box, computed in floating point from the composed form; up to
    t = 2 s the bracket is positive at some states, so a bound below a positive value would show."""
    params = (1.5, 6.0, 1.0, 1.5)
    box = [(e, e * (1 + w)), (al, al + w), (th, th + w), (vt, vt + w)]
    u = SC.bracket_upper(_fns(), B.balls(box), t, params, mean_value=mean_value)
    for f in where:
        p = [lo + fi * (hi - lo) for (lo, hi), fi in zip(box, f)]
        value = float(_BRACKET(*p, t, *params))
        assert value <= u + 1e-9 * max(1.0, abs(value))


def test_a_box_where_the_bracket_is_positive_is_never_proven():
    """At t = 1 s the bracket h0 + t/2 h1 is positive at some states near the origin: on a small box
    around such a state the bound stays above the value there, and no period certificate holds."""
    params, t = (1.5, 6.0, 1.0, 1.5), 1.0
    rng = np.random.default_rng(4)
    n = 20000
    pts = [rng.uniform(0.05, 0.5, n), rng.uniform(-0.3, 0.3, n), rng.uniform(-3.1, 3.1, n), rng.uniform(0, 2, n)]
    values = _BRACKET(*pts, t, *params)
    assert np.any(values > 0)
    for i in np.flatnonzero(values > 0)[:5]:
        p = [float(x[i]) for x in pts]
        box = [(p[0], p[0] * 1.01), (p[1], p[1] + 0.01), (p[2], p[2] + 0.01), (p[3], p[3] + 0.01)]
        for mean_value in SC.MEAN_VALUE:
            assert SC.bracket_upper(_fns(), B.balls(box), t, params, mean_value=mean_value) >= values[i]
        assert SC.box_period(_fns(), params, box, t, target=t) == 0.0
        assert BR.period_bound(_fns(), params, box, t) > 0


def test_the_reduced_bracket_decides_a_box_near_the_origin_the_natural_one_left_open():
    """A box next to N = {e < 0.2, |alpha| < 0.1} where the natural enclosure of h0 + t/2 h1 reaches
    above 0 (its values over the box lie in about [-0.070, -0.042]: lambda varies with theta_e and
    v_t across it): with lambda out the bracket is below -0.015, the period 0.02 s is certified
    there, and the exact flow from sampled states of the box does decrease V."""
    box = [(0.2, 0.22888938916012408), (0.0, 0.09817477042468105), (1.1780972450961726, 1.3744467859455347),
           (1.96875, 2.0)]
    fns, params = _fns(), (1.5, 6.0, 1.0, 1.5)
    xs = B.balls(box)
    assert not fns["bracket"](*xs, 0.02, *params)[0] < 0
    assert SC.bracket_upper(fns, xs, 0.02, params) < -0.015
    assert SC.box_period(fns, params, box, 0.02, target=0.02) == 0.02
    V1 = sp.lambdify(_ARGS, S.V_moved, "numpy")
    rng = np.random.default_rng(9)
    e, al, th, vt = (rng.uniform(lo, hi, 5000) for lo, hi in box)
    assert np.all(V1(e, al, th, vt, 0.02, *params) < 0.5 * (e ** 2 + al ** 2 + th ** 2))
