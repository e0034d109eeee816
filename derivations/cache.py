"""A disk cache for the slow steps of the derivations (simplify, solve, integrate).

``cached(key, compute)`` returns ``compute()``, stored as a pickle under a
folder named by the hash of every source file of ``derivations/`` and the
versions of sympy and Python: editing any derivation (or upgrading sympy)
invalidates the whole cache, so a cached result is always the one the current
sources would compute. A missing or unreadable entry is computed again.

The folder is ``$INTERCEPTION_CACHE/derivations`` (default
``~/.cache/interception/derivations``); ``INTERCEPTION_NO_CACHE=1`` turns the
cache off.
"""

import functools
import hashlib
import os
import pathlib
import pickle
import sys
import tempfile

import sympy as sp

_SOURCES = pathlib.Path(__file__).resolve().parent


@functools.cache
def source_hash():
    """SHA-256 of the derivation sources (sorted by name), sympy's and Python's versions."""
    h = hashlib.sha256()
    for path in sorted(_SOURCES.glob("*.py")):
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    h.update(f"sympy {sp.__version__} python {sys.version_info[:2]}".encode())
    return h.hexdigest()


def folder():
    """The cache folder of the current sources."""
    root = pathlib.Path(os.environ.get("INTERCEPTION_CACHE", pathlib.Path.home() / ".cache" / "interception"))
    return root / "derivations" / source_hash()[:16]


def enabled():
    return os.environ.get("INTERCEPTION_NO_CACHE", "") in ("", "0")


def cached(key, compute):
    """``compute()``, read from the cache when the current sources stored it."""
    if not enabled():
        return compute()
    path = folder() / f"{key}.pickle"
    try:
        with open(path, "rb") as f:
            return pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError):
        pass
    value = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        # write beside, then rename: a concurrent reader sees the whole file or none
        with tempfile.NamedTemporaryFile("wb", dir=path.parent, delete=False, suffix=".tmp") as f:
            pickle.dump(value, f, protocol=pickle.HIGHEST_PROTOCOL)
        os.replace(f.name, path)
    except OSError:
        pass  # a read-only home: compute every time
    return value
