"""The shipped recordings' oracles, kept as a record in the package.

The oracle (:mod:`~interception.comparison.oracle`) stays the truth; this record only
spares every comparison (``interception compare``, the book) its hundred-odd
solves over the recorded people of :data:`interception.people.pedestrians.RECORDINGS`
(tracks of :data:`~interception.comparison.compare.MIN_DURATION` s or more, the
recorded-person start). Each entry holds one person's answer (found,
certified, the minimum arrival time, the horizon, the grid) under a key that
hashes everything the answer depends on: the oracle's own cache key (the
person's sampled path, hence the recording; the robot's start and limits; the
oracle's settings and ``VERSION``) and the source of the functions that set up,
solve and certify the problem (:data:`SOURCE`). A changed recording, limit,
setting or oracle is a new key, which the record does not hold: the oracle is
then solved as before. The tests check that the record is current and that
solving drawn entries anew gives them back.

Refresh it with ``interception compare --recompute`` (or :func:`recompute`).
"""

import functools
import hashlib
import inspect
import json
import pathlib

from interception.comparison import oracle

#: The committed record.
PATH = pathlib.Path(__file__).resolve().parent.parent / "data" / "oracles.json"
#: The oracle's functions whose source enters every key.
SOURCE = ("band", "_person", "_key", "_walking", "_arrival", "_rk4", "_guesses", "_problem", "_initial", "_one",
          "_refine", "within_reach", "_solve", "certificate_error")
#: The figures an entry keeps (an :class:`~interception.comparison.oracle.OracleResult` without its path).
FIELDS = ("scenario", "mode", "found", "certified", "time_s", "horizon_s", "intervals", "refinement",
          "certificate_error", "message", "out_of_reach")


@functools.cache
def source_hash():
    """SHA-256 of the source of the oracle's functions (:data:`SOURCE`)."""
    h = hashlib.sha256()
    for name in SOURCE:
        h.update(inspect.getsource(getattr(oracle, name)).encode())
    return h.hexdigest()


def key(scenario, mode="pose"):
    """The record's key of ``scenario``'s oracle (over the scenario's duration)."""
    horizon = float(scenario.duration)
    _, _, values = oracle._person(scenario.walker, horizon)
    return hashlib.sha256(f"{oracle._key(scenario, mode, horizon, values)}\n{source_hash()}".encode()) \
        .hexdigest()[:32]


def people(min_duration=None):
    """The recorded scenarios the record covers: ``(recording name, person id, scenario)``."""
    from interception.people import pedestrians
    from interception.simulation import scenarios
    from interception.comparison import compare

    min_duration = compare.MIN_DURATION if min_duration is None else min_duration
    out = []
    for name, path in pedestrians.RECORDINGS.items():
        for p in pedestrians.people(path, min_duration):
            out.append((name, p, scenarios.recorded(path, p, seed=p, min_duration=min_duration)))
    return out


@functools.lru_cache(maxsize=4)
def _load(path, stamp):
    return json.loads(pathlib.Path(path).read_text())["entries"]


def load(path=PATH):
    """The record's entries, ``{key: entry}`` (empty without a record)."""
    path = pathlib.Path(path)
    if not path.exists():
        return {}
    return _load(str(path), path.stat().st_mtime_ns)


def lookup(scenario, mode="pose", path=PATH):
    """The recorded :class:`~interception.comparison.oracle.OracleResult` of ``scenario``
    (without the path: ``t``, ``pose`` and ``controls`` empty), or None when the
    record does not hold its key."""
    entry = load(path).get(key(scenario, mode))
    if entry is None:
        return None
    return oracle.OracleResult(**{f: entry[f] for f in FIELDS})


def entry(result, recording, person):
    """The record's entry of an :class:`~interception.comparison.oracle.OracleResult`."""
    out = {f: getattr(result, f) for f in FIELDS}
    out.update(recording=recording, person=int(person))
    return out


def recompute(processes=2, path=PATH, progress=False):
    """Solve the oracle of every person :func:`people` lists anew (no cache) and
    write the record to ``path``; returns the number of entries."""
    from interception.parallel import parallel_map

    listed = people()
    results = parallel_map(functools.partial(oracle.solve, cache=False), [s for _, _, s in listed], processes,
                           progress, "oracles")
    entries = {key(s): entry(r, name, p) for (name, p, s), r in zip(listed, results)}
    text = json.dumps({"about": "interception.comparison.oracle_record: the shipped recordings' oracles; refresh with "
                                "`interception compare --recompute`", "entries": entries}, indent=1, sort_keys=True)
    pathlib.Path(path).write_text(text + "\n")
    return len(entries)
