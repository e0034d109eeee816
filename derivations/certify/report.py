"""``interception verify``: run the claims, print them, compare with the committed record.

The record (``record.json`` beside this module) holds each claim's status as
last committed; ``thorough.json`` the certificates' figures of the last
thorough run. A claim that the record has as "proven" or "certified" and
that is now anything else is a regression: the exit status is then 1.
"""

import json
import pathlib

RECORD = pathlib.Path(__file__).with_name("record.json")
#: The certificates' figures of the last thorough run (``verify --thorough --write-record``), for the book.
THOROUGH = pathlib.Path(__file__).with_name("thorough.json")
ESTABLISHED = ("proven", "certified")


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


def write_thorough(claims, budget=None, path=None):
    """Store the certificates' figures (and the budget they had) as the committed thorough figures."""
    from . import claims as C

    kept = [c for c in claims if c["method"] == "certificate"]
    doc = {"budget": budget or C.BUDGETS["thorough"], "claims": kept}
    pathlib.Path(path or THOROUGH).write_text(json.dumps(doc, indent=1, default=float) + "\n")


def main(as_json=False, thorough=False, write_record=False, out=None):
    """Run, print, and return the exit status (0, or 1 on a regression)."""
    from . import claims as C

    out = out or print
    claims = C.run(thorough=thorough)
    record = load_record()
    regressed = regressions(claims, record)
    if as_json:
        out(json.dumps({"claims": claims, "profile": "thorough" if thorough else "quick",
                        "regressed": regressed}, indent=2, default=float))
    else:
        out(text(claims, regressed))
    if write_record:
        RECORD.write_text(json.dumps(record_of(claims), indent=2, sort_keys=True) + "\n")
        if thorough:
            write_thorough(claims)
    return 1 if regressed else 0
