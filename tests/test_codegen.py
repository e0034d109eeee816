"""Code generation: the committed functions are up to date, generation is
deterministic, ``check`` names what is stale, the manifest says what each
function is, the runtime needs no sympy, and the printer's casadi forms of
the functions lambdify would print as Python control flow evaluate right.
"""

import dataclasses
import fcntl
import hashlib
import inspect
import json
import math
import os
import shutil
import subprocess
import sys

import casadi as ca
import mpmath
import pytest
import sympy as sp

from derivations import catalog, codegen
from derivations.__main__ import main
from derivations.catalog import Port, Spec

ROOT = codegen.SOURCE_DIR.parent
EPS = 2.0 ** -52
GENERATED = codegen.DEFAULT_OUT


def _run(*args):
    return subprocess.run([sys.executable, *args], cwd=ROOT, capture_output=True, text=True, timeout=300)


def test_committed_files_are_up_to_date():
    result = _run("-m", "derivations", "--check")
    assert result.returncode == 0, result.stderr
    assert "up to date" in result.stdout


def _read(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


@pytest.fixture(scope="session")
def generation(tmp_path_factory):
    """One fresh generation (``codegen.write``) for the session: its folder (which the
    tests copy, never change), the source of every function lambdify built for it
    (with its spec's name), and the id of the process that made it.

    Test processes (pytest-xdist) share it: the first to take the lock generates."""
    root = tmp_path_factory.getbasetemp().parent
    folder, sources = root / "generation", root / "generation-lambdify.json"
    with open(root / "generation.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not sources.exists():
            recorded, real, build_one = [], codegen.sp.lambdify, codegen.to_casadi
            current = [None]

            def recording(*args, **kwargs):
                fn = real(*args, **kwargs)
                recorded.append((current[0], inspect.getsource(fn)))
                return fn

            def named(spec):
                current[0] = spec.name
                try:
                    return build_one(spec)
                finally:
                    current[0] = None

            codegen.sp.lambdify, codegen.to_casadi = recording, named
            try:
                codegen.write(folder)
            finally:
                codegen.sp.lambdify, codegen.to_casadi = real, build_one
            sources.write_text(json.dumps({"pid": os.getpid(), "lambdify": recorded}))
    made = json.loads(sources.read_text())
    return folder, made["lambdify"], made["pid"]


def test_generation_is_deterministic(generation, tmp_path):
    # This process twice into one folder (the session's generation, if this
    # process made it, then again over a copy of it), and the committed files
    # (written by another process, and up to date by the test above): the same bytes.
    folder, _, made_by = generation
    if made_by == os.getpid():
        shutil.copytree(folder, tmp_path, dirs_exist_ok=True)
    else:  # another test process made the session's: this one's first is here
        codegen.write(tmp_path)
        assert _read(tmp_path) == _read(folder)
    first = _read(tmp_path)
    codegen.write(tmp_path)
    assert _read(tmp_path) == first
    assert set(first) == {s.name + ".casadi" for s in catalog.SPECS} | {codegen.MANIFEST}
    assert [name for name, data in first.items() if (GENERATED / name).read_bytes() != data] == []


def test_bytes_do_not_depend_on_sympy_state(generation):
    # sympy names Dummies _Dummy_<count> and sorts them by that name, so their
    # order flips when the count gains a digit (_Dummy_10000 < _Dummy_9999):
    # generated terms must not be ordered by Dummies. Build each function with
    # the count just before such a crossing (moved forward only, so no two
    # Dummies share a number), and compare with a build away from one.
    normal = [(generation[0] / f"{spec.name}.casadi").read_text() for spec in catalog.SPECS]
    digits = len(str(sp.Dummy._count)) + 1
    straddling = []
    for k, spec in enumerate(catalog.SPECS):
        sp.Dummy._count = max(sp.Dummy._count, 10 ** (digits + k) - 1)
        straddling.append(codegen.to_casadi(spec).serialize())
    assert [s.name for s, a, b in zip(catalog.SPECS, normal, straddling) if a != b] == []


@pytest.fixture
def copy(generation, tmp_path):
    """A fresh generation in a temporary folder (a copy of the session's), with check() clean on it."""
    out = tmp_path / "generated"
    shutil.copytree(generation[0], out)
    assert codegen.check(out) == []
    return out


def test_check_names_the_stale_function(copy, monkeypatch):
    index = next(i for i, s in enumerate(catalog.SPECS) if s.name == "control_law")
    spec = catalog.SPECS[index]
    changed = dataclasses.replace(spec, outputs=(
        dataclasses.replace(spec.outputs[0], expr=2 * spec.outputs[0].expr),) + spec.outputs[1:])
    specs = catalog.SPECS[:index] + (changed,) + catalog.SPECS[index + 1:]
    monkeypatch.setattr(codegen, "SPECS", specs)
    reasons = codegen.check(copy)
    assert reasons == ["control_law: stale (its derivation changed)"]


def test_check_names_a_tampered_file(copy):
    path = copy / "saturate.casadi"
    data = bytearray(path.read_bytes())
    data[-2] = ord("a") if data[-2] != ord("a") else ord("b")
    path.write_bytes(bytes(data))
    reasons = codegen.check(copy)
    assert len(reasons) == 1 and "saturate" in reasons[0] and "saturate.casadi" in reasons[0]


def test_check_names_missing_and_unexpected_functions(copy):
    (copy / "switch_law.casadi").unlink()
    manifest = json.loads((copy / codegen.MANIFEST).read_text())
    manifest["functions"].append(dict(manifest["functions"][0], name="retired_function"))
    (copy / codegen.MANIFEST).write_text(json.dumps(manifest))
    reasons = codegen.check(copy)
    assert "switch_law: not generated" in reasons
    assert "retired_function: generated but no longer derived" in reasons
    assert len(reasons) == 2


def test_check_from_the_command_line_fails_when_stale(copy, capsys):
    (copy / "saturate.casadi").write_text("tampered")
    assert main(["--check", "--out", str(copy)]) == 1
    assert "saturate" in capsys.readouterr().err
    codegen.write(copy)
    assert main(["--check", "--out", str(copy)]) == 0


def test_manifest_describes_every_function():
    manifest = json.loads((GENERATED / codegen.MANIFEST).read_text())
    assert manifest["sources_sha256"] == codegen.sources_digest()
    assert manifest["casadi_version"] == ca.__version__
    entries = {f["name"]: f for f in manifest["functions"]}
    assert list(entries) == [s.name for s in catalog.SPECS]
    for spec in catalog.SPECS:
        entry = entries[spec.name]
        assert entry["equations"] == spec.equations and entry["equations"]
        for key, ports in (("inputs", spec.inputs), ("outputs", spec.outputs)):
            assert [(p["name"], p["unit"]) for p in entry[key]] == [(p.name, p.unit) for p in ports]
            assert all(p["unit"] for p in entry[key])
        assert entry["fingerprint"] == codegen.fingerprint(spec)
        data = (GENERATED / f"{spec.name}.casadi").read_bytes()
        assert entry["file_sha256"] == hashlib.sha256(data).hexdigest()


def test_runtime_does_not_import_sympy():
    code = (
        "import sys\n"
        "import interception, interception.control.controller, interception.generated\n"
        "from interception import generated\n"
        "[generated.load(name) for name in generated.FUNCTIONS]\n"
        "bad = sorted(m for m in sys.modules if m.split('.')[0] in ('sympy', 'derivations', 'mpmath'))\n"
        "print(bad)\n"
        "sys.exit(1 if bad else 0)\n"
    )
    result = _run("-c", code)
    assert result.returncode == 0, result.stdout + result.stderr


# ------------------------------------------------------------------ printer
X, Y = sp.symbols("x y", real=True)


def _function(expr, *symbols):
    """The casadi Function codegen builds for one expression (the real path)."""
    symbols = symbols or (X,)
    spec = Spec("probe", "", "", tuple(Port(s.name, s, "1") for s in symbols), (Port("out", sp.sympify(expr), "1"),))
    fn = codegen.to_casadi(spec)
    assert fn.is_a("SXFunction")
    return lambda *args: float(fn(*args))


POINTS = (-2.0, -1.0, -1e-300, 0.0, 1e-300, 0.5, 1.0, 3.0)


@pytest.mark.parametrize("expr", [
    sp.Piecewise((X ** 2, X < 0), (sp.cos(X), X < 1), (X, True)),
    sp.Piecewise((X, X > 0)),  # no branch true: nan, as in sympy
    sp.Piecewise((1, sp.Eq(X, 0)), (0, True)),
    sp.sign(X), sp.Abs(X), sp.Heaviside(X),
    sp.Max(X, 1, -X), sp.Min(X, 0.5, X ** 2), sp.Max(X, 0) + sp.Min(X, 0),
    sp.sinc(X), sp.sinc(2 * X) * X,
], ids=str)
def test_printer_one_argument(expr):
    f = _function(expr)
    for p in POINTS:
        want = float(expr.subs(X, p))  # sympy's nan where no branch holds
        got = f(p)
        assert (math.isnan(want) and math.isnan(got)) or got == pytest.approx(want, rel=1e-15, abs=1e-300), (p, got, want)


@pytest.mark.parametrize("expr", [
    sp.Piecewise((1, sp.And(X > 0, Y > 0)), (0, True)),
    sp.Piecewise((1, sp.Or(X > 0, Y > 0)), (0, True)),
    sp.Piecewise((1, sp.And(X > 0, Y > 0, X < Y)), (2, sp.Or(X < -1, Y < -1)), (3, True)),
    sp.Piecewise((1, ~sp.And(X > 0, Y > 0)), (0, True)),
    sp.Piecewise((1, sp.Xor(X > 0, Y > 0)), (0, True)),
], ids=str)
def test_printer_logic(expr):
    f = _function(expr, X, Y)
    for p in POINTS:
        for q in (-2.0, 0.0, 0.7, 2.5):
            assert f(p, q) == float(expr.subs({X: p, Y: q})), (p, q)


def test_sinc_value_and_derivatives_near_zero():
    a = ca.SX.sym("a")
    f = codegen.to_casadi(Spec("probe", "", "", (Port("x", X, "1"),), (Port("out", sp.sinc(X), "1"),)))
    d1 = ca.jacobian(f(a), a)
    d2 = ca.jacobian(d1, a)
    derivatives = ca.Function("derivatives", [a], [f(a), d1, d2])
    first, second = (float(q) for q in derivatives(0.0)[1:])
    assert first == 0.0 and second == pytest.approx(-1 / 3, rel=1e-15)
    # Both sides of the switch between the Taylor polynomial and sin(a)/a at
    # |a| = 0.01. The derivatives of sin(a)/a cancel (terms of size 1/a^2 and
    # 1/a^3 there): 1.1e-14 and 3.2e-12 are the errors at the switch.
    with mpmath.workdps(40):
        for point in (0.0, 1e-300, -1e-9, 1e-4, -0.0099999, 0.01, 0.0100001, -0.05, 0.3, 2.0):
            got = [float(q) for q in derivatives(point)]
            want = [mpmath.diff(mpmath.sinc, point, k) for k in range(3)]
            assert abs(got[0] - want[0]) <= 2 * EPS
            assert abs(got[1] - want[1]) <= 1e-13
            assert abs(got[2] - want[2]) <= 1e-11


def test_no_math_qualified_calls(generation):
    # Every function of the catalog goes through lambdify with the printer; a
    # ``math.cos`` of an SX is nan without an error, so it must never appear.
    # (The sources lambdify printed for the session's generation, spec by spec.)
    recorded = generation[1]
    # one lambdify for the outputs, and one per common subexpression of a shared spec
    assert [name for name, _ in recorded if name is not None] == [name for name, _ in recorded]
    assert {name for name, _ in recorded} == {spec.name for spec in catalog.SPECS}
    sources = [source for _, source in recorded]
    for source in sources:
        for module in ("math.", "numpy.", "mpmath.", "sympy.", "cmath."):
            assert module not in source, source
        assert "Dummy" not in source, source  # see test_bytes_do_not_depend_on_sympy_state
    # The printer itself qualifies nothing, even for functions math has.
    printed = codegen.CasadiPrinter().doprint(sp.cos(X) + sp.atan2(Y, X) + sp.sqrt(X) + sp.exp(Y) + sp.pi)
    assert "math" not in printed


def test_shared_build_equals_the_plain_one_and_is_smaller():
    # Sharing the common subexpressions changes how a function is built, not what
    # it computes: the arrival widening nests its fixed-point bracket, whose
    # printed form repeats each level in full.
    import dataclasses
    import numpy as np
    spec = next(s for s in catalog.SPECS if s.name == "arrival_widening")
    assert spec.shared
    shared, plain = codegen.to_casadi(spec), codegen.to_casadi(dataclasses.replace(spec, shared=False))
    assert shared.n_instructions() * 20 < plain.n_instructions()
    rng = np.random.default_rng(0)
    for _ in range(500):
        args = [rng.uniform(0, 1.5), rng.uniform(-np.pi, np.pi), rng.uniform(0, 10), rng.uniform(0.1, 3),
                rng.uniform(0.5, 5), rng.uniform(0, 0.3), rng.uniform(0, 0.2), rng.uniform(0.1, 3),
                rng.uniform(0.3, 1.5), rng.uniform(0.2, 1.0)]
        a, b = float(shared(*args)), float(plain(*args))
        assert abs(a - b) <= 1e-12 * max(1.0, abs(b))


def test_a_wrap_is_generated_without_atan2_sin_or_cos():
    """The wrap of an angle, atan2(sin a, cos a) in the derivations (also as sympy writes
    that of a difference, atan2(-sin(-a), cos(-a))), is generated as arithmetic: an angle
    in (-pi, pi] as it is, bit for bit (a zero's sign aside), another the same angle in
    (-pi, pi] to rounding, the equal of atan2(sin a, cos a) on the circle."""
    from interception import generated as G

    a, b = sp.symbols("a b", real=True)
    for expr in (sp.atan2(sp.sin(a), sp.cos(a)), sp.atan2(-sp.sin(b - a), sp.cos(b - a))):
        assert codegen.generated_form(expr).has(codegen.WrappedAngle)
    assert not codegen.generated_form(sp.atan2(sp.sin(a), sp.cos(b))).has(codegen.WrappedAngle)
    f = G.wrap_angle
    ops = {f.instruction_id(k) for k in range(f.n_instructions())}
    assert not ops & {ca.OP_ATAN2, ca.OP_SIN, ca.OP_COS}
    inside = [math.pi, math.nextafter(-math.pi, 0), math.nextafter(math.pi, 0), 1e-300, -1e-300, 0.5, -2.0, 3.0]
    for x in inside:
        assert float(f(x)) == x
    for x in (-math.pi, 3 * math.pi, -3 * math.pi, math.nextafter(math.pi, 4), 7.0, -7.0, 100.25, -1000.5,
              *(k * 2 * math.pi + d for k in (-5, -1, 1, 5) for d in (-3.0, -1e-9, 0.0, 1e-9, 3.0))):
        got, want = float(f(x)), math.atan2(math.sin(x), math.cos(x))
        assert -math.pi - 1e-15 <= got <= math.pi + 1e-15, x
        on_circle = abs(math.remainder(got - want, 2 * math.pi))
        assert on_circle <= 1e-15 * max(1.0, abs(x)) * 8, x
