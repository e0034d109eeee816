"""The generated casadi functions compute what the derivation says.

Every catalog entry is compared, as loaded by ``interception.generated``,
with its sympy expression evaluated independently of casadi (lambdify with
mpmath at 40 digits), on hypothesis-drawn inputs that include the edges:
alpha at 0, +-1e-300, +-1e-9 and +-pi, e at 0 and 1e-12, zero commands.
Input ranges follow from each port: its unit (angles in [-pi, pi]) and its
symbol's sign assumptions (distances >= 0, gains and limits > 0).
"""

import functools
import math

import casadi as ca
import mpmath
import pytest
import sympy as sp
from sympy.printing.pycode import MpmathPrinter
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples

from derivations import catalog, control as ctl
from derivations.symbols import alpha, e, unsinc
from interception import generated as G

SPECS = catalog.SPECS
EXAMPLES = examples(200)
REL = 1e-12
DPS = 40

# Magnitude of the inputs by unit: a room-sized scene, walking and driving speeds.
MAGNITUDE = {"m": 50.0, "m/s": 5.0, "rad/s": 5.0, "1/s": 10.0, "s": 10.0, "1": 1.0}
ANGLE_EDGES = (0.0, 1e-300, -1e-300, 1e-9, -1e-9, math.pi, -math.pi, math.pi - 1e-9, -math.pi + 1e-9)
SIGNED_EDGES = (0.0, 1e-12, -1e-12, 1e-9, -1e-9, 1.0, -1.0)
NONNEGATIVE_EDGES = (0.0, 1e-12, 1.0)
POSITIVE_EDGES = (1e-12, 1e-3, 1.0)


def singular_at_zero_e(spec):
    """Whether an output of ``spec`` has no value at e = 0 (a 1/e, eq. 13)."""
    if e not in {p.expr for p in spec.inputs}:
        return False
    return any(unsinc(p.expr).subs(e, 0).has(sp.nan, sp.zoo, sp.oo, -sp.oo) for p in spec.outputs)


def domain(port, spec):
    """(low, high, edges) of an input port, from its unit and its symbol."""
    sym = port.expr
    if port.unit == "rad" and not sym.is_nonnegative:
        return -math.pi, math.pi, ANGLE_EDGES
    m = math.pi if port.unit == "rad" else MAGNITUDE.get(port.unit, 10.0)
    if sym == e and singular_at_zero_e(spec):
        return 1e-12, m, (1e-12, 1.0)
    if sym.is_positive:
        return 1e-12, m, POSITIVE_EDGES
    if sym.is_nonnegative:
        return 0.0, m, NONNEGATIVE_EDGES
    return -m, m, SIGNED_EDGES


#: Physical quantities other than angles are 0 or at least this large: the
#: square of a smaller one underflows (|xi| = sqrt(xi1^2 + xi2^2) of 1e-160 m
#: is 0 in doubles), and no sensor reports such a length or speed.
TINY = 1e-150


def _physical(port, strategy):
    return strategy if port.unit == "rad" else strategy.filter(lambda q: q == 0 or abs(q) >= TINY)


def inputs(spec):
    strategies = []
    for port in spec.inputs:
        low, high, edges = domain(port, spec)
        drawn = _physical(port, st.floats(low, high))
        strategies.append(st.one_of(st.sampled_from(edges), drawn, drawn))
    return st.tuples(*strategies)


def edge_rows(spec):
    """Deterministic rows that put every edge value of every input in play."""
    edges = [domain(p, spec)[2] for p in spec.inputs]
    return [tuple(col[k % len(col)] for col in edges) for k in range(max(len(col) for col in edges))]


class Undefined(Exception):
    """The reference has no value here (atan2(0, 0)): the output is a convention."""


def _atan2(y_, x_):
    if y_ == 0 and x_ == 0:
        raise Undefined
    return mpmath.atan2(y_, x_)


MODULES = [{"atan2": _atan2}, "mpmath"]


def reference(spec):
    """(value, magnitude) mpmath functions per output, each its own lambdify of
    the whole tree. sympy's sinc prints as sin(x)/x with its value 1 at 0, which
    mpmath evaluates as is (checked below). ``SharedReference`` computes the same."""
    symbols = [p.expr for p in spec.inputs]
    return [(sp.lambdify(symbols, p.expr, modules=MODULES), sp.lambdify(symbols, magnitude(p.expr), modules=MODULES))
            for p in spec.outputs]


class _SharedPrinter(MpmathPrinter):
    """lambdify's mpmath printer, with each shared subtree printed as a call of its own
    function (``_s<k>(_m, _x)``, its value kept in the memo ``_m``) and the inputs as ``_x[i]``."""

    def __init__(self, inputs, shared):
        super().__init__({"fully_qualified_modules": False, "inline": True, "allow_unknown_functions": True,
                          "user_functions": {k: k for k in MODULES[0]}})
        self.inputs = {s: i for i, s in enumerate(inputs)}
        self.shared = shared
        self.names = {}
        self.top = None

    def _print(self, expr, **kwargs):
        if isinstance(expr, sp.Basic) and expr in self.shared and not (hash(expr) == hash(self.top) and expr == self.top):
            return f"_s{self.names.setdefault(expr, len(self.names))}(_m, _x)"
        return super()._print(expr, **kwargs)

    def _print_Symbol(self, expr):
        if expr in self.inputs:
            return f"_x[{self.inputs[expr]}]"
        return super()._print_Symbol(expr)

    def body(self, expr):
        self.top = expr
        return self.doprint(expr)


def _shared_subtrees(exprs):
    """The subtrees (not atoms) that occur more than once in the trees of ``exprs``."""
    seen, shared, stack = set(), set(), list(exprs)
    while stack:
        node = stack.pop()
        if node.is_Atom:
            continue
        if node in seen:
            shared.add(node)
            continue
        seen.add(node)
        stack.extend(node.args)
    return shared


class SharedReference:
    """What ``reference`` computes, each subtree that recurs (in the outputs and their
    magnitudes) evaluated once per point: printed as lambdify prints it for mpmath, as a
    function of its own whose value is kept for the point. Every subtree is evaluated
    only where the whole tree's printed form evaluates it (a Piecewise's branch only
    where its condition holds), in the same order, so a pole or an atan2(0, 0) raises
    where and as it does there."""

    def __init__(self, spec):
        values = [p.expr for p in spec.outputs]
        sizes = [magnitude(v) for v in values]
        printer = _SharedPrinter([p.expr for p in spec.inputs], _shared_subtrees(values + sizes))
        lines = [f"def _value{i}(_m, _x):\n    return {printer.body(v)}\n" for i, v in enumerate(values)]
        lines += [f"def _size{i}(_m, _x):\n    return {printer.body(v)}\n" for i, v in enumerate(sizes)]
        done = 0
        while done < len(printer.names):  # the functions of the shared subtrees, as they are called
            node = list(printer.names)[done]
            lines.append(f"def _s{done}(_m, _x):\n    if {done} in _m:\n        return _m[{done}]\n"
                         f"    _v = _m[{done}] = {printer.body(node)}\n    return _v\n")
            done += 1
        namespace = dict(sp.lambdify([], 0, modules=MODULES).__globals__)
        exec(compile("\n".join(lines), f"<reference of {spec.name}>", "exec"), namespace)
        self.values = [namespace[f"_value{i}"] for i in range(len(values))]
        self.sizes = [namespace[f"_size{i}"] for i in range(len(values))]
        self.shared = len(printer.names)


def test_mpmath_reference_handles_sinc():
    f = sp.lambdify([alpha], sp.sinc(alpha), modules="mpmath")
    with mpmath.workdps(DPS):
        assert f(mpmath.mpf(0)) == 1
        assert f(mpmath.mpf("1e-300")) == 1
        assert abs(f(mpmath.mpf("0.5")) - mpmath.sin(0.5) / 0.5) < mpmath.mpf(10) ** (-DPS + 2)


EPS = 2.0 ** -53  # unit roundoff of a double


#: Build an expression as written: sympy's automatic simplification off.
AS_WRITTEN = sp.evaluate(False)


@functools.cache
def magnitude(expr):
    """A sympy expression bounding the rounding error of ``expr`` in doubles, in units of EPS.

    Forward error analysis, one rule per node: a sum or product of terms of
    magnitudes M_i has an error of a few EPS times sum(M_i) or prod(M_i),
    whatever the value (cancellation keeps the terms' error); a function adds
    its slope times its argument's error (|f'| <= 1 for sin, cos, sinc); a
    division amplifies the relative error of the divisor. Where nothing
    cancels this is a few times |expr|; where terms cancel to ~0 it is the size
    of the terms, which is the error any evaluation in doubles can have.

    The rule of a subtree depends on the subtree alone: it is computed once per
    subtree (a tree that nests one many times is a small graph). The bound is
    built as written (``AS_WRITTEN``, sympy's evaluation off): the same value as
    sympy's simplified form, without its searches through large terms (a Max's
    pairwise comparisons, an Abs's walk of its argument).
    """
    if expr.is_Atom:
        return sp.Abs(expr)
    args = expr.args
    if expr.is_Add or expr.is_Mul or isinstance(expr, (sp.Max, sp.Min)):
        terms = [magnitude(a) for a in args]
        with AS_WRITTEN:
            return (sp.Mul if expr.is_Mul else sp.Max if isinstance(expr, (sp.Max, sp.Min)) else sp.Add)(*terms)
    if expr.is_Pow and args[1].is_Number:
        base, power = args
        m = magnitude(base)
        if power.is_integer and power > 0:
            with AS_WRITTEN:
                return m ** power
        if power == sp.S.Half:
            # An error d of the argument moves sqrt by d / (2 sqrt|u|), or by
            # sqrt(d) when |u| is itself at the rounding level (a double root).
            with AS_WRITTEN:
                return sp.Abs(expr) + m / (2 * sp.sqrt(sp.Max(sp.Abs(base), EPS * m, UNDERFLOW)))
        slope = abs(power)
        with AS_WRITTEN:
            return sp.Abs(expr) * (1 + slope * m / sp.Abs(base))
    if isinstance(expr, sp.atan2):
        y_, x_ = args
        my, mx = magnitude(y_), magnitude(x_)
        with AS_WRITTEN:
            return sp.Abs(expr) + (my + mx) / sp.sqrt(x_ ** 2 + y_ ** 2)
    if isinstance(expr, sp.Abs):
        return magnitude(args[0])
    if isinstance(expr, sp.sign):
        return sp.S.Zero
    if isinstance(expr, sp.Piecewise):
        branches = [(magnitude(val), cond) for val, cond in args]
        with AS_WRITTEN:
            return sp.Piecewise(*branches)
    if isinstance(expr, sp.exp):
        m = magnitude(args[0])
        with AS_WRITTEN:
            return sp.Abs(expr) * (1 + m)
    if isinstance(expr, (sp.sin, sp.cos, sp.sinc)) or len(args) == 1:
        # Slope at most 1 (sin, cos, sinc; assumed for any other one-argument function).
        m = magnitude(args[0])
        with AS_WRITTEN:
            return sp.Abs(expr) + m
    raise NotImplementedError(f"no rounding rule for {type(expr).__name__}")


#: Doubles hold nothing below 5e-324: a product of the 1e-300 edge values
#: underflows to 0 (or a subnormal), an absolute error far below this.
UNDERFLOW = 1e-300
#: The error bound is a few EPS per rounding times the magnitude; the largest
#: error seen over the catalog is 2.6 EPS times it.
ROUNDINGS = 16


def deviation(port, got, want):
    """|got - want|; angles next to +-pi compared modulo 2 pi.

    At the cut of atan2 a double rounding of the argument's sign moves the
    value from pi to -pi (and mpmath has no -0.0): the same angle.
    """
    diff = got - want
    if port.unit == "rad" and abs(abs(want) - mpmath.pi) < 1e-6:
        diff = (diff + mpmath.pi) % (2 * mpmath.pi) - mpmath.pi
    return abs(diff)


def close(port, got, want, size):
    """|got - want| <= REL |want| + ROUNDINGS EPS size + UNDERFLOW.

    The floor is the rounding error bound of the expression as written (see
    ``magnitude``): a few 1e-15 of the value where nothing cancels, well below
    REL, and the size of the cancelling terms where the value is ~0.
    """
    return deviation(port, got, want) <= REL * abs(want) + ROUNDINGS * EPS * size + UNDERFLOW


@pytest.mark.parametrize("spec", SPECS, ids=lambda s: s.name)
def test_generated_matches_sympy(spec):
    fn = G.load(spec.name)
    assert fn.name_in() == [p.name for p in spec.inputs]
    assert fn.name_out() == [p.name for p in spec.outputs]
    matches_reference(spec, fn)


def matches_reference(spec, fn):
    """Assert that the casadi function ``fn`` computes ``spec``'s outputs: at the edge
    rows and at EXAMPLES drawn inputs, within ``close`` of the mpmath reference."""
    ref = SharedReference(spec)
    counts = {"examples": 0, "compared": [0] * len(spec.outputs), "poles": 0}

    def compare(args):
        out = fn(*args)
        out = out if isinstance(out, tuple) else (out,)
        with mpmath.workdps(DPS):
            exact = [mpmath.mpf(a) for a in args]
            memo = {}  # the shared subtrees' values at this point
            for i, (port, value, size, got) in enumerate(zip(spec.outputs, ref.values, ref.sizes, out)):
                got = float(got)
                try:
                    want = value(memo, exact)
                except Undefined:  # a convention (atan2(0, 0)), but a finite one
                    assert math.isfinite(got), (port.name, args)
                    continue
                except ZeroDivisionError:  # a pole of the expression: no value to compare
                    counts["poles"] += 1
                    continue
                bound = size(memo, exact)
                assert math.isfinite(got), (port.name, args)
                assert close(port, got, want, bound), (port.name, args, got, float(want), float(bound))
                counts["compared"][i] += 1

    for row in edge_rows(spec):
        compare(row)

    @settings(max_examples=EXAMPLES)
    @given(inputs(spec))
    def drawn(args):
        counts["examples"] += 1
        compare(args)

    drawn()
    assert counts["examples"] >= EXAMPLES
    # Rows where an output is atan2(0, 0) or a pole (hypothesis draws zeros
    # often: up to a fifth of the rows for theta_e) are not comparisons of
    # that output; most rows still are.
    assert min(counts["compared"]) >= EXAMPLES / 2, counts


@pytest.mark.parametrize("name", ["time_to_go", "arrival_trailing", "fade_predict", "turn_step_jacobian"])
def test_shared_reference_is_the_whole_tree_evaluated(name):
    """SharedReference gives, at 40 digits, the values and bounds of each output's
    whole tree lambdified alone, and raises where it raises (Piecewise, atan2, poles)."""
    spec = catalog.BY_NAME[name]
    plain, shared = reference(spec), SharedReference(spec)
    rows = edge_rows(spec) + [tuple(low + (high - low) * ((k * 0.618034 + j * 0.414214) % 1)
                                    for j, (low, high, _) in enumerate(domain(p, spec) for p in spec.inputs))
                              for k in range(30)]

    def outcome(f, *args):
        try:
            return f(*args)
        except Undefined:
            return "undefined"
        except ZeroDivisionError:
            return "pole"

    for row in rows:
        with mpmath.workdps(DPS):
            exact, memo = [mpmath.mpf(a) for a in row], {}
            for (value, size), shared_value, shared_size in zip(plain, shared.values, shared.sizes):
                want, got = outcome(value, *exact), outcome(shared_value, memo, exact)
                if isinstance(want, str) or isinstance(got, str):
                    assert want == got, (name, row)
                    continue
                for w, g in ((want, got), (size(*exact), shared_size(memo, exact))):
                    assert abs(g - w) <= mpmath.mpf(10) ** (-DPS + 8) * abs(w), (name, row, g, w)


def _off_by(fn, delta):
    """``fn`` with its first output moved by delta (1 + |value|)."""
    args = [ca.SX.sym(n) for n in fn.name_in()]
    outs = fn(*args)
    outs = list(outs) if isinstance(outs, tuple) else [outs]
    outs[0] = outs[0] + delta * (1 + ca.fabs(outs[0]))
    return ca.Function(fn.name() + "_wrong", args, outs, fn.name_in(), fn.name_out())


@pytest.mark.parametrize("name", ["detour_standoff_point", "arrival_widening"])
def test_a_wrong_function_fails_the_comparison(name):
    """The comparison catches a generated function off by a micrometre."""
    spec = catalog.BY_NAME[name]
    with pytest.raises(AssertionError, match=spec.outputs[0].name):
        matches_reference(spec, _off_by(G.load(name), 1e-6))


# ------------------------------------------- finite everywhere in the domain
NO_NAN = ("control_law", "switch_law", "saturate", "closed_loop", "lyapunov_closed_loop",
          "error_coordinates", "predict_goal", "unicycle_step")
WIDE = 1e3


def wide_inputs(spec):
    """Any finite input the port allows, far beyond the physical ranges (but
    not where a product overflows): angles unwrapped, zeros and edges in."""
    strategies = []
    for port in spec.inputs:
        _, _, edges = domain(port, spec)
        edges = edges + ((math.pi, -math.pi, 0.0) if port.unit != "rad" and not port.expr.is_nonnegative else ())
        if port.expr.is_positive:
            low, high = 1e-9, WIDE
        elif port.expr.is_nonnegative:
            low, high = 0.0, WIDE
        else:
            low, high = -WIDE, WIDE
        strategies.append(st.one_of(st.sampled_from(tuple(e_ for e_ in edges if e_ >= low)), st.floats(low, high)))
    return st.tuples(*strategies)


@pytest.mark.parametrize("name", NO_NAN)
def test_finite_for_finite_input(name):
    spec = catalog.BY_NAME[name]
    fn = G.load(name)
    count = [0]

    def finite(args):
        out = fn(*args)
        out = out if isinstance(out, tuple) else (out,)
        assert all(math.isfinite(float(o)) for o in out), (args, out)

    zeros = tuple(1e-9 if p.expr.is_positive else 0.0 for p in spec.inputs)  # e = 0, alpha = 0, xi = v_t = 0
    finite(zeros)
    for a in (math.pi, -math.pi):
        finite(tuple(a if p.unit == "rad" else z for p, z in zip(spec.inputs, zeros)))
    for row in edge_rows(spec):
        finite(row)

    @settings(max_examples=EXAMPLES)
    @given(wide_inputs(spec))
    def drawn(args):
        count[0] += 1
        finite(args)

    drawn()
    assert count[0] >= EXAMPLES


# ------------------------------------------------- d omega / d alpha at 0
def test_control_law_derivative_at_alpha_zero():
    spec = catalog.BY_NAME["control_law"]
    fn = G.control_law
    args = [ca.SX.sym(p.name) for p in spec.inputs]
    outs = fn(*args)
    a = args[[p.name for p in spec.inputs].index("alpha")]
    jac = ca.Function("d_control_law_d_alpha", args, [ca.jacobian(o, a) for o in outs])
    symbols = [p.expr for p in spec.inputs]
    exact = [sp.lambdify(symbols, sp.limit(sp.diff(unsinc(ctl.law[k]), alpha), alpha, 0), modules="mpmath")
             for k in ("v", "omega")]
    points = [(2.0, 0.3, -0.3, 1.2, 0.5, 2.0), (0.0, -1.0, 2.5, 0.0, 1.0, 1.0), (1e-12, math.pi, 0.0, 4.0, 3.0, 1e-3)]
    for e_, th, s_, vt, k1_, k2_ in points:
        point = (e_, 0.0, th, s_, vt, k1_, k2_)
        got = [float(q) for q in jac(*point)]
        with mpmath.workdps(DPS):
            want = [f(*(mpmath.mpf(p) for p in point)) for f in exact]
        for g, w in zip(got, want):
            assert math.isfinite(g)
            assert abs(g - w) <= REL * abs(w) + 1e-15
    # It is not zero: omega' = k2 + k1 (1 + |v| cos^2 sigma) (1 + 0) at alpha = 0.
    assert float(jac(*(1.0, 0.0, 0.7, 0.0, 0.0, 0.5, 2.0))[1]) == pytest.approx(2.5, rel=1e-15)



# ------------------------------------------------- scalar calls through buffers
def test_scalar_calls_through_buffers_are_the_plain_calls():
    """evaluate's scalar path (casadi's FunctionBuffer, one per function and
    thread) gives the numbers of a plain casadi call, bit for bit, for every
    generated function of scalars; threads calling at once get their own."""
    import threading

    import numpy as np

    from interception import evaluate

    rng = np.random.default_rng(5)
    for spec in catalog.BY_NAME.values():
        fn = G.load(spec.name)
        args = tuple(float(a) for a in rng.uniform(0.1, 2.0, fn.n_in()))
        plain = fn.call(list(args))
        assert evaluate.evaluate(spec.name, *args) == tuple(float(o) for o in plain), spec.name
    fn, results = G.load("relative_step"), {}

    def work(k):
        args = (0.1 * k, 1.0, 2.0 + k, -1.0, 0.5, 0.3 * k, 0.02)
        want = tuple(float(o) for o in fn.call(list(args)))
        results[k] = all(evaluate.evaluate("relative_step", *args) == want for _ in range(300))
    threads = [threading.Thread(target=work, args=(k,)) for k in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert results == {k: True for k in range(4)}
