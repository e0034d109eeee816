"""The camera's random numbers of a whole episode, drawn in C.

:func:`~interception.simulation.camera.episode_draws` takes two numpy calls per frame,
which for a 20 s episode (300 frames) costs several times the episode's own
evaluation in the batch engine. Here the same draws are taken by one C call
per episode that runs numpy's own generator functions
(``random_standard_uniform``, ``random_standard_normal`` of the static library
``numpy/random/lib/libnpyrandom.a`` that numpy ships for C extensions) on the
episode's Generator itself: the same numbers, bit for bit, in the same order
(the tests compare them with the numpy calls). The library is compiled once
with the system compiler and cached like the batch engine's
(:mod:`~interception.build`); without a compiler or without numpy's library,
or with ``INTERCEPTION_NATIVE_DRAWS=0`` in the environment, :func:`native` is
None and the numpy calls are used.
"""

import ctypes
import functools
import hashlib
import os
import pathlib
import subprocess
import tempfile

import numpy as np

from interception import build

#: One episode's draws, in the order the camera takes them (camera.lock_on_draws, camera.frame_draws).
SOURCE = r"""
#include <stdint.h>
#include "numpy/random/bitgen.h"

double random_standard_uniform(bitgen_t *);
double random_standard_normal(bitgen_t *);

/* out: (frames + 1) x 6, row-major: the lock-on's six normals, then per frame
   u_miss, u_outlier, n_depth, n_bearing, u_depth, u_bearing. */
void interception_episode_draws(bitgen_t *g, int64_t frames, double *out) {
    int64_t j;
    int i;
    for (i = 0; i < 6; i++) out[i] = random_standard_normal(g);
    for (j = 1; j <= frames; j++) {
        double *o = out + 6 * j;
        o[0] = random_standard_uniform(g);
        o[1] = random_standard_uniform(g);
        o[2] = random_standard_normal(g);
        o[3] = random_standard_normal(g);
        o[4] = random_standard_uniform(g);
        o[5] = random_standard_uniform(g);
    }
}
"""


def _numpy_random_library():
    """(include directory, path of libnpyrandom.a), or None if numpy does not ship them."""
    root = pathlib.Path(np.__file__).parent
    include, lib = pathlib.Path(np.get_include()), root / "random" / "lib" / "libnpyrandom.a"
    if not (include / "numpy" / "random" / "bitgen.h").exists() or not lib.exists():
        return None
    return include, lib


@functools.cache
def native():
    """The compiled ``(generator, frames, out) -> None`` (a ctypes function), or None."""
    if os.environ.get("INTERCEPTION_NATIVE_DRAWS", "1") == "0":
        return None
    cc, found = build.compiler(), _numpy_random_library()
    if cc is None or found is None:
        return None
    include, lib = found
    key = hashlib.sha256("\n".join((SOURCE, *cc, np.__version__, str(lib), str(lib.stat().st_size))).encode())
    path = build.cache_dir() / f"episode_draws-{key.hexdigest()[:24]}.so"
    if not path.exists():
        with tempfile.TemporaryDirectory(dir=path.parent) as work:
            source = pathlib.Path(work) / "episode_draws.c"
            source.write_text(SOURCE)
            built = pathlib.Path(work) / path.name
            result = subprocess.run([cc[0], *build.FLAGS, "-I", str(include), "-o", str(built), str(source), str(lib),
                                     "-lm"], capture_output=True, text=True)
            if result.returncode != 0:
                return None
            os.replace(built, path)  # atomic: concurrent builders leave one complete library
    try:
        function = ctypes.CDLL(str(path)).interception_episode_draws
    except OSError:
        return None
    function.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p]
    function.restype = None
    return function


_POINTER = ctypes.pythonapi.PyCapsule_GetPointer
_POINTER.restype, _POINTER.argtypes = ctypes.c_void_p, [ctypes.py_object, ctypes.c_char_p]


def episode_draws(rng, frames, out):
    """Fill ``out`` (C-contiguous, (frames + 1) x 6) from the Generator ``rng`` in C;
    False (nothing drawn) when the C library is not available."""
    function = native()
    if function is None:
        return False
    generator = rng.bit_generator
    with generator.lock:
        # the bitgen_t from the generator's capsule (its .ctypes builds five ctypes objects a call)
        function(_POINTER(generator.capsule, b"BitGenerator"), int(frames), out.ctypes.data)
    return True
