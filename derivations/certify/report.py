"""``interception verify``: run the claims, print them, compare with the committed record.

The record (``record.json`` beside this module) holds each claim's status as
last committed; ``thorough.json`` the certificates' figures of the last
thorough run. A claim that the record has as "proven" or "certified" and
that is now anything else is a regression: the exit status is then 1.
"""

import hashlib
import json
import pathlib
import sys

RECORD = pathlib.Path(__file__).with_name("record.json")
#: The certificates' figures of the last thorough run (``verify --thorough --write-record``), for the book.
THOROUGH = pathlib.Path(__file__).with_name("thorough.json")
ESTABLISHED = ("proven", "certified")
#: What the quick report reads: the derivations (and the record), the package it checks (its
#: defaults, policy and generated functions) and the tests the errata run.
INPUTS = ("derivations", "interception", "tests")


def inputs_key(root=None):
    """SHA-256 of every file the report depends on (``INPUTS`` under the project root, caches
    excepted) and of the versions of Python and of the libraries that evaluate it.

    A report saved with this key (``interception verify --save``) is the report a fresh run
    would print while the key is unchanged: the book reads it instead of running again."""
    import importlib.metadata as md

    root = pathlib.Path(root) if root else pathlib.Path(__file__).resolve().parents[2]
    h = hashlib.sha256()
    for top in INPUTS:
        for path in sorted((root / top).rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix != ".pyc":
                h.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    for dist in ("sympy", "python-flint", "casadi", "numpy"):
        try:
            version = md.version(dist)
        except md.PackageNotFoundError:
            version = "absent"
        h.update(f"{dist} {version}\0".encode())
    h.update(f"python {sys.version_info[:3]}".encode())
    return h.hexdigest()


def load_saved(path, profile="quick", root=None):
    """The report saved at ``path`` if it was made from the current inputs with ``profile``, else None."""
    try:
        doc = json.loads(pathlib.Path(path).read_text())
    except (OSError, ValueError):
        return None
    if doc.get("key") != inputs_key(root) or doc.get("profile") != profile:
        return None
    return doc


def load_record(path=None):
    try:
        return json.loads(pathlib.Path(path or RECORD).read_text())
    except FileNotFoundError:
        return {}


def record_of(claims):
    """The record's form: {claim id: status}."""
    return {c["id"]: c["status"] for c in claims}


def regressions(claims, record):
    """The claims established in the record that are not established now (missing ones included)."""
    now = record_of(claims)
    return sorted(i for i, status in record.items() if status in ESTABLISHED and now.get(i) not in ESTABLISHED)


def text(claims, regressed=()):
    """A plain-text report: one block per claim."""
    lines = []
    for c in claims:
        mark = "  REGRESSED" if c["id"] in regressed else ""
        lines.append(f"[{c['status']:>9}] {c['id']} ({c['method']}){mark}")
        lines.append(f"            {c['statement']}")
        for k, v in c["figures"].items():
            if k == "table":
                lines.append(f"            {k}:")
                for row in v:
                    lines.append("              " + ", ".join(f"{a}={_fmt(b)}" for a, b in row.items()))
            else:
                lines.append(f"            {k}: {_fmt(v)}")
    counts = {}
    for c in claims:
        counts[c["status"]] = counts.get(c["status"], 0) + 1
    lines.append("summary: " + ", ".join(f"{n} {s}" for s, n in sorted(counts.items())))
    if regressed:
        lines.append("regressed (established in the record, not now): " + ", ".join(regressed))
    return "\n".join(lines)


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.6g}"
    if isinstance(v, list) and v and isinstance(v[0], (list, tuple)):
        return "[" + ", ".join("[" + ", ".join(_fmt(x) for x in row) + "]" for row in v) + "]"
    return str(v)


def write_thorough(claims, budget=None, path=None, key=None):
    """Store the certificates' figures, the budget they had and the key of what made them
    (:func:`.claims.certificate_key`) as the committed thorough figures."""
    from . import claims as C

    budget = budget or C.BUDGETS["thorough"]
    kept = [c for c in claims if c["method"] == "certificate"]
    doc = {"key": key or C.certificate_key(budget), "budget": budget, "claims": kept}
    pathlib.Path(path or THOROUGH).write_text(json.dumps(doc, indent=1, default=float) + "\n")


def main(as_json=False, thorough=False, write_record=False, out=None, save=None):
    """Run, print, and return the exit status (0, or 1 on a regression).

    ``save``: also write the JSON report, with :func:`inputs_key` taken before the run, to that
    file (its folder made)."""
    from . import claims as C

    out = out or print
    key = inputs_key() if save else None
    # the key of the thorough record is taken before the run, from the sources the run reads
    certificates = C.certificate_key(C.BUDGETS["thorough"]) if thorough and write_record else None
    claims = C.run(thorough=thorough, log=C.stderr_log() if thorough else None)
    record = load_record()
    regressed = regressions(claims, record)
    doc = {"claims": claims, "profile": "thorough" if thorough else "quick", "regressed": regressed}
    if as_json:
        out(json.dumps(doc, indent=2, default=float))
    else:
        out(text(claims, regressed))
    if save:
        path = pathlib.Path(save)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_text(json.dumps({**doc, "key": key}, indent=1, default=float) + "\n")
        tmp.replace(path)
    if write_record:
        RECORD.write_text(json.dumps(record_of(claims), indent=2, sort_keys=True) + "\n")
        if thorough:
            write_thorough(claims, key=certificates)
    return 1 if regressed else 0
