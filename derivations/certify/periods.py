"""The certified sampling period T_max for a grid of gains (claim 1), as a committed record.

Each entry is a bisection on T over certificates (:func:`bisect_period`):
:func:`.sampled.prove_period` over the region of the quick certificate
(``claims.PERIOD_REGION``, outside N) at a trial period, which is certified
(every box proven: the bound is convex in T, so V(k+1) < V(k) for every
period up to it) or not (a box left at the depth limit or the budget); the
largest certified trial is T_max, the least trial not certified bounds what
this budget can show. The runs take minutes per gain pair, so they are made
offline (``python -m derivations.certify.periods``) and stored in
``periods.json`` with the hash of what they evaluated (:func:`key`): the
printed ball functions and the certifier's sources. A test checks that the
record is current; the book renders it.
"""

import hashlib
import json
import math
import pathlib
import sys
import time

RECORD = pathlib.Path(__file__).with_name("periods.json")
#: The gains of the table (1/s): k1 across with the default k2, k2 across with the default k1.
GRID = {"k1": (0.75, 1.5, 3.0), "k2": (3.0, 6.0, 12.0)}
#: The box budget of one entry and the largest period tried (s).
BUDGET = {"max_boxes": 60_000, "max_depth": 32, "start": 0.02, "steps": 3}
#: The certifier's own sources: what decides, besides the printed expressions (the budget and
#: the grid are in the record, and the test compares them with ``BUDGET`` and ``GRID``).
_CODE = ("boxes.py", "enclose.py", "sampled.py", "../arb.py")


def key(fns=None):
    """SHA-256 of the printed ball functions of the certificate and the certifier's sources."""
    from . import sampled as SC

    fns = fns or SC.functions()
    h = hashlib.sha256()
    for src in fns["sources"]:
        h.update(src.encode() + b"\0")
    here = pathlib.Path(__file__).parent
    for name in _CODE:
        h.update(name.encode() + b"\0" + (here / name).read_bytes() + b"\0")
    return h.hexdigest()


def bisect_period(fns, params, region, start=0.02, steps=3, max_boxes=60_000, max_depth=32):
    """Bisection on T (doubling until a trial fails, then geometric midpoints) over certificates.

    Returns ``(T_max, T_failed, trials)``: the largest trial certified (0 if none), the least
    trial not certified (None if none), and each trial's figures."""
    from . import sampled as SC

    lo, hi, t, trials = 0.0, None, start, []
    for _ in range(steps):
        begin = time.process_time()
        cert = SC.prove_period(fns, params, region, t, max_boxes=max_boxes, max_depth=max_depth,
                               stop_at_first=True)
        ok = cert["boxes_undecided"] == 0
        trials.append({"T": t, "certified": ok, "boxes": cert["boxes_proven"] + cert["splits"],
                       "cpu_seconds": round(time.process_time() - begin, 1)})
        if ok:
            lo = t
        else:
            hi = t
        t = (2 * lo if hi is None else (hi / 2 if lo == 0 else math.sqrt(lo * hi)))
    return lo, hi, trials


def gains(defaults):
    """The (k1, k2) pairs of the table: the defaults, then each gain varied with the other at its default."""
    k1, k2 = defaults["k1"], defaults["k2"]
    pairs = [(k1, k2)] + [(a, k2) for a in GRID["k1"] if a != k1] + [(k1, b) for b in GRID["k2"] if b != k2]
    return pairs


def table(budget=None, pairs=None, log=None):
    """The record: {"key", "budget", "region", "limits", "rows": [{"k1", "k2", "T_max", ...}]}."""
    from . import claims as C
    from . import sampled as SC

    budget = dict(budget or BUDGET)
    d = C.defaults()
    region_def = C.PERIOD_REGION
    region = SC.region(d["e_switch"], region_def["e_max"], region_def["vt_max"], region_def["excluded"])
    fns = SC.functions()
    rows = []
    for k1, k2 in pairs or gains(d):
        start = time.process_time()
        t_max, t_failed, trials = bisect_period(
            fns, (k1, k2, d["v_max"], d["omega_max"]), region, start=budget["start"], steps=budget["steps"],
            max_boxes=budget["max_boxes"], max_depth=budget["max_depth"])
        row = {"k1": k1, "k2": k2, "T_max": t_max, "T_not_certified": t_failed, "trials": trials,
               "cpu_seconds": round(time.process_time() - start, 1)}
        rows.append(row)
        if log:
            log(json.dumps(row))
    return {"key": key(fns), "budget": budget, "region": {**region_def, "e_min": d["e_switch"]},
            "limits": {"v_max": d["v_max"], "omega_max": d["omega_max"]}, "defaults": [d["k1"], d["k2"]],
            "rows": rows}


def load(path=None):
    try:
        return json.loads(pathlib.Path(path or RECORD).read_text())
    except FileNotFoundError:
        return None


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    doc = table(log=lambda s: print(s, flush=True))
    path = pathlib.Path(argv[0]) if argv else RECORD
    path.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
