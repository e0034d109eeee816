"""sympy expressions as functions of python-flint ``arb`` balls (rigorous interval arithmetic).

``lambdify_arb(args, exprs)`` prints the expressions (common subexpressions
shared) as Python source calling only ``arb`` operations, so that evaluating
it on balls returns balls that contain every value the expressions take on
them: outward rounding on every operation, products and reciprocals from the
balls' endpoints (arb's midpoint-radius product of wide balls loses their
signs: [76, 225] [0.5, 0.85] [2.9, 4.5] reaches below 0), rational constants as exact
quotients, decimal constants as enclosing balls, ``Max``/``Min``/``Abs`` and
``sinc`` as arb's own (``sinc`` is finite across 0). What arb cannot bound
comes back as a non-finite ball (division by a ball containing 0, ``sqrt`` of
a ball reaching below 0), never as a wrong finite one. An expression with
anything else (``Piecewise``, a comparison, an unknown function) is refused.
"""

import sympy as sp
from sympy.printing.str import StrPrinter

try:
    import flint
except ImportError as exc:  # pragma: no cover - an optional dependency
    raise ImportError("rigorous evaluation needs python-flint: pip install 'interception[verify]'") from exc

_FUNCTIONS = {
    "sin": "sin", "cos": "cos", "tan": "tan", "exp": "exp", "log": "log", "atan": "atan",
    "sinc": "sinc", "asin": "asin", "acos": "acos", "sinh": "sinh", "cosh": "cosh", "tanh": "tanh",
}


class ArbPrinter(StrPrinter):
    """Python source over ``arb`` (the names are bound by :func:`lambdify_arb`)."""

    def _print_Function(self, expr):
        name = type(expr).__name__
        if name not in _FUNCTIONS or len(expr.args) != 1:
            raise NotImplementedError(f"no rigorous arb form for {name}")
        return f"({self._print(expr.args[0])}).{_FUNCTIONS[name]}()"

    def _print_atan2(self, expr):
        y, x = expr.args
        return f"_atan2({self._print(y)}, {self._print(x)})"

    def _print_Abs(self, expr):
        return f"_abs({self._print(expr.args[0])})"

    def _minmax(self, expr, op):
        args = [self._print(a) for a in expr.args]
        out = args[0]
        for a in args[1:]:
            out = f"_{op}({out}, {a})"
        return out

    def _print_Max(self, expr):
        return self._minmax(expr, "max")

    def _print_Min(self, expr):
        return self._minmax(expr, "min")

    def _print_Integer(self, expr):
        return f"_A({int(expr)})"

    def _print_Rational(self, expr):
        return f"(_A({expr.p}) / {expr.q})"

    def _print_Float(self, expr):
        return f"_arb('{sp.Float(expr, 30)}')"

    def _print_Pi(self, expr):
        return "_PI"

    def _print_Mul(self, expr):
        factors = expr.as_ordered_factors()
        out = self._print(factors[0])
        for f in factors[1:]:
            out = f"_mul({out}, {self._print(f)})"
        return out

    def _print_Pow(self, expr, rational=False):
        base, exp = expr.args
        b = self._print(base)
        if exp == -1:
            return f"_inv({b})"
        if exp == sp.S.Half:
            return f"_sqrt({b})"
        if exp == -sp.S.Half:
            return f"(1 / _sqrt({b}))"
        if exp.is_Integer:
            k = int(exp)
            if k >= 0:
                return f"_pow({b}, {k})"
            return f"_inv(_pow({b}, {-k}))"
        if exp.is_Rational and exp.q == 2:
            k = int(exp.p)
            return f"_pow(_sqrt({b}), {k})" if k > 0 else f"(1 / _pow(_sqrt({b}), {-k}))"
        raise NotImplementedError(f"no rigorous arb form for the power {expr}")

    def _print_Relational(self, expr):
        raise NotImplementedError("comparisons have no ball form")

    def _print_Piecewise(self, expr):
        raise NotImplementedError("Piecewise has no ball form here")

    def _print_Symbol(self, expr):
        raise NotImplementedError(f"free symbol {expr} is not an argument")


def _safe(name):
    return "_x" + "".join(c if c.isalnum() else "_" for c in name)


def arb_source(args, exprs, name="f"):
    """The Python source of ``name(*args) -> tuple of arb`` for the expressions."""
    args = list(args)
    exprs = [sp.sympify(x) for x in exprs]
    names = {a: sp.Symbol(f"_a{i}") for i, a in enumerate(args)}
    exprs = [x.xreplace(names) for x in exprs]
    missing = set().union(*(x.free_symbols for x in exprs)) - set(names.values())
    if missing:
        raise ValueError(f"expressions have symbols that are not arguments: {sorted(map(str, missing))}")
    replacements, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("_t"), optimizations=None)

    class _Printer(ArbPrinter):
        def _print_Symbol(self, s):
            if s.name.startswith("_a") or s.name.startswith("_t"):
                return s.name
            return super()._print_Symbol(s)

    p = _Printer()
    params = ", ".join(names[a].name for a in args)
    lines = [f"def {name}({params}):"]
    lines += [f"    {names[a].name} = _A({names[a].name})" for a in args]
    lines += [f"    {t.name} = {p.doprint(x)}" for t, x in replacements]
    lines.append(f"    return ({', '.join(p.doprint(x) for x in reduced)},)")
    return "\n".join(lines) + "\n"


def _A(x):
    return x if isinstance(x, (flint.arb, Dual)) else flint.arb(x)


def _hull(lo, hi):
    """The ball of [lo, hi] for exact (point) endpoints."""
    return lo if lo == hi else lo.union(hi)


def _ball_max(a, b):
    # arb's own max returns a ball centred at 0 for a max of wide balls: bound the endpoints instead
    lo = a.lower() if a.lower() >= b.lower() else b.lower()
    hi = a.upper() if a.upper() >= b.upper() else b.upper()
    return _hull(lo, hi)


def _ball_min(a, b):
    lo = a.lower() if a.lower() <= b.lower() else b.lower()
    hi = a.upper() if a.upper() <= b.upper() else b.upper()
    return _hull(lo, hi)


def _ball_abs(a):
    lo, hi = a.lower(), a.upper()
    if lo >= 0:
        return a
    if hi <= 0:
        return -a
    return _hull(flint.arb(0), -lo if -lo >= hi else hi)


def _sqrt(a):
    """sqrt over the non-negative part of the ball: the real square root is
    defined there only, and a sum of squares whose ball reaches below 0 by
    rounding is not nan."""
    if isinstance(a, Dual):
        return a.sqrt()
    a = _A(a)
    return a.nonnegative_part().sqrt() if a.is_finite() else a.sqrt()


def _pow(a, k):
    """a**k for an integer k >= 0, from the endpoints (arb's own x**2 of a ball
    around 0 reaches below 0, and sqrt of a sum of such squares is then nan)."""
    if isinstance(a, Dual):
        return a ** k
    a = _A(a)
    if k == 0:
        return flint.arb(1)
    if k == 1 or not a.is_finite():
        return a ** k
    if k % 2 == 0:
        a = _ball_abs(a)
    lo, hi = a.lower() ** k, a.upper() ** k  # monotone on the (now) sign-definite or odd case
    return _hull(lo.lower(), hi.upper())


def _endpoints_product(a, b):
    """The product of two finite balls from their endpoints (the hull of the corner products)."""
    al, ah, bl, bh = a.lower(), a.upper(), b.lower(), b.upper()
    if al >= 0 and bl >= 0:
        return _hull((al * bl).lower(), (ah * bh).upper())
    if ah <= 0 and bh <= 0:
        return _hull((ah * bh).lower(), (al * bl).upper())
    if al >= 0 and bh <= 0:
        return _hull((ah * bl).lower(), (al * bh).upper())
    if ah <= 0 and bl >= 0:
        return _hull((al * bh).lower(), (ah * bl).upper())
    ps = (al * bl, al * bh, ah * bl, ah * bh)
    lo, hi = ps[0].lower(), ps[0].upper()
    for p in ps[1:]:
        pl, ph = p.lower(), p.upper()
        if pl < lo:
            lo = pl
        if ph > hi:
            hi = ph
    return _hull(lo, hi)


def _imul(a, b):
    """a * b for arb balls: arb's own when one is a point (exact then), else from the endpoints."""
    if a.rad() == 0 or b.rad() == 0 or not (a.is_finite() and b.is_finite()):
        return a * b
    return _endpoints_product(a, b)


def _mul(a, b):
    if isinstance(a, Dual) or isinstance(b, Dual):
        return Dual.lift(a) * b
    if not isinstance(a, flint.arb) or not isinstance(b, flint.arb):
        return _A(a) * b if not isinstance(b, flint.arb) else a * b
    return _imul(a, b)


def _iinv(a):
    """1 / a for an arb ball: [1 / hi, 1 / lo] when it excludes 0, else arb's (not finite)."""
    if a.rad() == 0 or not a.is_finite() or a.contains(0):
        return 1 / a
    lo, hi = (1 / a.upper()).lower(), (1 / a.lower()).upper()
    return _hull(lo, hi)


def _inv(a):
    if isinstance(a, Dual):
        return a._inverse()
    return _iinv(_A(a))


def _max(a, b):
    if isinstance(a, Dual) or isinstance(b, Dual):
        return Dual.lift(a).max(b)
    a, b = _A(a), _A(b)
    if not (a.is_finite() and b.is_finite()):
        return a.max(b)
    return _ball_max(a, b)


def _min(a, b):
    if isinstance(a, Dual) or isinstance(b, Dual):
        return Dual.lift(a).min(b)
    a, b = _A(a), _A(b)
    if not (a.is_finite() and b.is_finite()):
        return a.min(b)
    return _ball_min(a, b)


def _abs(a):
    if isinstance(a, Dual):
        return abs(a)
    a = _A(a)
    return _ball_abs(a) if a.is_finite() else abs(a)


def _atan2(y, x):
    if isinstance(y, Dual) or isinstance(x, Dual):
        return Dual.atan2(Dual.lift(y), Dual.lift(x))
    return flint.arb.atan2(_A(y), _A(x))


class Dual:
    """A ball with an enclosure of its gradient: forward-mode differentiation over arb.

    Evaluating a function printed by :func:`arb_source` on ``Dual`` arguments
    gives the ball of its values and the balls of its partial derivatives
    over the argument balls, as the mean value form
    f(X) in f(c) + sum_i df/dx_i(X) (X_i - c_i) needs. At the kinks of
    ``abs``, ``max`` and ``min`` the derivative ball is the union of both
    sides' (valid for the mean value form of a piecewise smooth function).
    """

    __slots__ = ("v", "d")

    def __init__(self, v, d):
        self.v, self.d = v, d

    @staticmethod
    def lift(x, n=None):
        if isinstance(x, Dual):
            return x
        return Dual(_A(x), None)

    def _pair(self, other):
        other = Dual.lift(other)
        if self.d is None and other.d is None:
            return other, [], []
        n = len(self.d if self.d is not None else other.d)
        a = self.d if self.d is not None else [flint.arb(0)] * n
        b = other.d if other.d is not None else [flint.arb(0)] * n
        return other, a, b

    def _chain(self, v, k):
        """The result v with derivative k * self.d."""
        return Dual(v, None if self.d is None else [_imul(_A(k), di) for di in self.d])

    def __add__(self, other):
        o, a, b = self._pair(other)
        return Dual(self.v + o.v, [x + y for x, y in zip(a, b)] if a else None)

    __radd__ = __add__

    def __neg__(self):
        return self._chain(-self.v, -1)

    def __sub__(self, other):
        return self + (-Dual.lift(other))

    def __rsub__(self, other):
        return Dual.lift(other) + (-self)

    def __mul__(self, other):
        o, a, b = self._pair(other)
        return Dual(_imul(self.v, o.v), [_imul(x, o.v) + _imul(self.v, y) for x, y in zip(a, b)] if a else None)

    __rmul__ = __mul__

    def __truediv__(self, other):
        o = Dual.lift(other)
        return self * o._inverse()

    def __rtruediv__(self, other):
        return Dual.lift(other) * self._inverse()

    def _inverse(self):
        r = _iinv(self.v)
        return self._chain(r, -_imul(r, r))

    def __pow__(self, k):
        if not isinstance(k, int):
            raise TypeError("only integer powers")
        if k == 0:
            return Dual(flint.arb(1), None if self.d is None else [flint.arb(0)] * len(self.d))
        return self._chain(_pow(self.v, k), k * _pow(self.v, k - 1))

    def __abs__(self):
        if self.v > 0:
            return self
        if self.v < 0:
            return -self
        hull = None if self.d is None else [di.union(-di) for di in self.d]
        return Dual(_ball_abs(self.v) if self.v.is_finite() else abs(self.v), hull)

    def _select(self, other, take_self_if, combined):
        o, a, b = self._pair(other)
        if take_self_if(self.v, o.v) is True:
            return self if self.d is not None or not a else Dual(self.v, a)
        if take_self_if(o.v, self.v) is True:
            return o if o.d is not None or not b else Dual(o.v, b)
        return Dual(combined(self.v, o.v), [x.union(y) for x, y in zip(a, b)] if a else None)

    def max(self, other):
        return self._select(other, lambda x, y: x > y, lambda x, y: _max(x, y))

    def min(self, other):
        return self._select(other, lambda x, y: x < y, lambda x, y: _min(x, y))

    def sin(self):
        s, c = self.v.sin_cos()
        return self._chain(s, c)

    def cos(self):
        s, c = self.v.sin_cos()
        return self._chain(c, -s)

    def sqrt(self):
        r = _sqrt(self.v)
        return self._chain(r, 1 / (2 * r))

    def rsqrt(self):
        r = self.v.rsqrt()
        return self._chain(r, -r * r * r / 2)

    def sinc(self):
        x = self.v
        value = x.sinc()
        if x.contains(0):
            # sinc'(x) = -int_0^1 t sin(x t) dt: |sinc'| <= min(|x| / 3, 1 / 2)
            m = flint.arb(x.abs_upper()) / 3
            m = m.min(flint.arb(1) / 2)
            slope = flint.arb(0, m.upper())
        else:
            slope = (x.cos() - value) / x
        return self._chain(value, slope)

    @staticmethod
    def atan2(y, x):
        v = flint.arb.atan2(y.v, x.v)
        r2 = x.v * x.v + y.v * y.v
        n = len(y.d if y.d is not None else x.d)
        dy = y.d if y.d is not None else [flint.arb(0)] * n
        dx = x.d if x.d is not None else [flint.arb(0)] * n
        return Dual(v, [(x.v * a - y.v * b) / r2 for a, b in zip(dy, dx)])


def lambdify_arb(args, exprs, name="f", key=None):
    """A function of ``len(args)`` arb balls (or numbers) returning a tuple of arb balls,
    each containing the value of the matching expression at every point of the balls.

    With ``key``, the printed source is kept in the derivations' cache under that key
    (invalidated with the derivation sources, like every cached step).
    """
    if key is None:
        src = arb_source(args, exprs, name)
    else:
        from .cache import cached

        src = cached(f"arb.{key}.{name}", lambda: arb_source(args, exprs, name))
    namespace = {"_arb": flint.arb, "_A": _A, "_atan2": _atan2, "_max": _max, "_min": _min, "_abs": _abs, "_pow": _pow, "_sqrt": _sqrt, "_PI": flint.arb.pi(),
                 "_mul": _mul, "_inv": _inv}
    exec(compile(src, f"<arb {name}>", "exec"), namespace)
    fn = namespace[name]
    fn.source = src
    return fn
