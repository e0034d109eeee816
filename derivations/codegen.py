"""sympy -> casadi: turn the catalog into saved casadi Functions and a manifest.

The printer maps the few sympy functions that lambdify would print as Python
control flow (which fails on casadi symbols) to casadi primitives, and prints
every other function unqualified, so that lambdify resolves it in the casadi
namespace (a ``math.cos`` applied to an SX returns nan without an error).
"""

import hashlib
import json
import pathlib

import casadi as ca
import sympy as sp
from sympy.printing.pycode import PythonCodePrinter

from .catalog import SPECS

SOURCE_DIR = pathlib.Path(__file__).resolve().parent
DEFAULT_OUT = SOURCE_DIR.parent / "interception" / "generated"
MANIFEST = "manifest.json"


class CasadiPrinter(PythonCodePrinter):
    """Prints sympy expressions as calls into the casadi module."""

    def __init__(self):
        super().__init__({"fully_qualified_modules": False, "inline": True, "allow_unknown_functions": True})

    def _fold(self, op, args):
        out = self._print(args[0])
        for a in args[1:]:
            out = f"{op}({out}, {self._print(a)})"
        return out

    def _print_Max(self, expr):
        return self._fold("fmax", expr.args)

    def _print_Min(self, expr):
        return self._fold("fmin", expr.args)

    def _print_sinc(self, expr):
        # Near 0, sin(a)/a is 0/0 and its derivatives cancel (casadi's second
        # derivative at 0 would be 0, not -1/3): there the Taylor polynomial,
        # whose next term a^8/9! is below 3e-22 for |a| < 0.01, gives the value
        # and the derivatives. Guard the argument, not only the result: both
        # branches are evaluated, and sin(0)/0 would put a nan into derivatives.
        a = self._print(expr.args[0])
        small = f"fabs({a}) < 0.01"
        safe = f"if_else({small}, 1, {a})"
        taylor = f"1 - ({a})**2/6 + ({a})**4/120 - ({a})**6/5040"
        return f"if_else({small}, {taylor}, sin({safe})/({safe}))"

    def _print_sign(self, expr):
        return f"sign({self._print(expr.args[0])})"

    def _print_Piecewise(self, expr):
        # No branch true: sympy's value is nan (casadi has no ``nan`` name).
        out = 'float("nan")'
        for value, cond in reversed(expr.args):
            out = self._print(value) if cond == sp.true else f"if_else({self._print(cond)}, {self._print(value)}, {out})"
        return out

    def _print_And(self, expr):
        return self._fold("logic_and", expr.args)

    def _print_Or(self, expr):
        return self._fold("logic_or", expr.args)

    def _print_Not(self, expr):
        return f"logic_not({self._print(expr.args[0])})"

    def _print_WrappedAngle(self, expr):
        # an angle in (-pi, pi] as it is (a zero's sign aside: casadi's if_else adds the
        # branches, -0 + 0), another a - 2 pi k, k the whole number of turns that brings it
        # there (the division alone could round an angle just above -pi to k = -1)
        a = self._print(expr.args[0])
        return f"if_else(logic_and(({a}) > -pi, ({a}) <= pi), {a}, ({a}) - 2*pi*ceil((({a}) - pi)/(2*pi)))"


class WrappedAngle(sp.Function):
    """``atan2(sin(a), cos(a))`` (``symbols.wrap``), as the generated code computes it:
    ``a`` itself when it is in (-pi, pi] (0 for -0), else ``a - 2 pi ceil((a - pi) / (2 pi))``, the
    same angle, in (-pi, pi] up to rounding (which may leave it an ulp beyond an end;
    atan2 of the sine and cosine would round too: to about 1e-16 for |a| near 1, 1e-13
    near 1000)."""

    nargs = 1


def _wrapped(expr):
    """The angle a of ``expr`` if it is a wrap, ``atan2(sin(a), cos(a))`` (or, as sympy
    writes the wrap of a difference, ``atan2(-sin(-a), cos(-a))``), else None."""
    if not isinstance(expr, sp.atan2) or not isinstance(expr.args[1], sp.cos):
        return None
    y, u = expr.args[0], expr.args[1].args[0]
    if y == sp.sin(u):
        return u
    if y == -sp.sin(u):
        return -u
    return None


def generated_form(expr):
    """The expression as it is generated: each wrap of an angle (``atan2(sin(a),
    cos(a))``, ``symbols.wrap``) as :class:`WrappedAngle`."""
    return expr.replace(lambda e: _wrapped(e) is not None, lambda e: WrappedAngle(_wrapped(e)))


def to_casadi(spec):
    """Build the casadi SX Function of one catalog entry."""
    # lambdify would replace the symbols whose names are not identifiers
    # (xi_1^*, |v_t^R|) by Dummies numbered in creation order, and terms print
    # in the order of those numbers: the same spec could give other bytes.
    # Symbols named after the ports (same assumptions) print the same always.
    plain = {p.expr: sp.Symbol(f"in_{p.name}", **p.expr.assumptions0) for p in spec.inputs}
    exprs = [generated_form(p.expr.xreplace(plain)) for p in spec.outputs]
    args = [ca.SX.sym(p.name) for p in spec.inputs]
    values = dict(zip(plain.values(), args))
    if spec.shared:
        # Each common subexpression is printed and built once, then used as a symbol.
        steps, exprs = sp.cse(exprs, symbols=sp.numbered_symbols("cse_"), optimizations=None)
        for name, sub in steps:
            values[name] = ca.SX(_lambdify(list(values), sub)(*values.values()))
    outs = [ca.SX(o) for o in _lambdify(list(values), exprs)(*values.values())]
    return ca.Function(spec.name, args, outs, [p.name for p in spec.inputs], [p.name for p in spec.outputs])


def _lambdify(symbols, exprs):
    return sp.lambdify(symbols, exprs, modules=[ca], printer=CasadiPrinter(), dummify=False)


def fingerprint(spec):
    """A hash of what a function computes: its ports and their sympy trees."""
    text = repr([(p.name, p.unit, sp.srepr(p.expr)) for p in spec.inputs + spec.outputs] + [spec.shared] * spec.shared)
    return hashlib.sha256(text.encode()).hexdigest()


def sources_digest():
    """sha256 over the derivation sources, in name order."""
    h = hashlib.sha256()
    for path in sorted(SOURCE_DIR.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _port(p):
    return {"name": p.name, "unit": p.unit, **({"doc": p.doc} if p.doc else {})}


def build(specs=SPECS):
    """Everything ``write`` would put on disk, as {file name: bytes}."""
    files, entries = {}, []
    for spec in specs:
        data = to_casadi(spec).serialize().encode()
        files[spec.name + ".casadi"] = data
        entries.append({
            "name": spec.name,
            "equations": spec.equations,
            "doc": spec.doc,
            "inputs": [_port(p) for p in spec.inputs],
            "outputs": [_port(p) for p in spec.outputs],
            "fingerprint": fingerprint(spec),
            "file_sha256": hashlib.sha256(data).hexdigest(),
        })
    manifest = {
        "generator": "python -m derivations",
        "sources_sha256": sources_digest(),
        "casadi_version": ca.__version__,
        "sympy_version": sp.__version__,
        "functions": entries,
    }
    files[MANIFEST] = (json.dumps(manifest, indent=2) + "\n").encode()
    return files


def write(out=DEFAULT_OUT):
    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    files = build()
    for stale in out.glob("*.casadi"):
        if stale.name not in files:
            stale.unlink()
    for name, data in files.items():
        (out / name).write_bytes(data)
    return sorted(files)


def check(out=DEFAULT_OUT):
    """Reasons the generated files in ``out`` are stale; empty when up to date.

    A function is stale when what it computes (its fingerprint) changed, when it
    is missing or unexpected, or when its file no longer matches the manifest.
    The manifest is stale when the derivation sources changed.
    """
    out = pathlib.Path(out)
    path = out / MANIFEST
    if not path.exists():
        return [f"{path}: missing"]
    manifest = json.loads(path.read_text())
    recorded = {f["name"]: f for f in manifest["functions"]}
    reasons = []
    for spec in SPECS:
        entry = recorded.pop(spec.name, None)
        file = out / (spec.name + ".casadi")
        if entry is None or not file.exists():
            reasons.append(f"{spec.name}: not generated")
        elif entry["fingerprint"] != fingerprint(spec):
            reasons.append(f"{spec.name}: stale (its derivation changed)")
        elif hashlib.sha256(file.read_bytes()).hexdigest() != entry["file_sha256"]:
            reasons.append(f"{spec.name}: {file.name} does not match the manifest")
    reasons += [f"{name}: generated but no longer derived" for name in recorded]
    if manifest.get("sources_sha256") != sources_digest():
        reasons.append(f"{MANIFEST}: stale (the derivation sources changed)")
    return reasons
