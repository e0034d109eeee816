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

/* numpy's default_rng(seed) for a whole number seed >= 0, in C: SeedSequence(seed)'s
   pool (mix_entropy over the seed's 32-bit words, least significant first) and
   generate_state(4, uint64), then PCG64 seeded with it (pcg64_set_seed: the
   128-bit LCG with the XSL-RR output), the generator numpy's PCG64 is. */
#define SS_XSHIFT 16
static uint32_t ss_hashmix(uint32_t value, uint32_t *hash_const) {
    value ^= *hash_const;
    *hash_const *= 0x931e8875u;
    value *= *hash_const;
    value ^= value >> SS_XSHIFT;
    return value;
}

static uint32_t ss_mix(uint32_t x, uint32_t y) {
    uint32_t result = 0xca01f9ddu * x - 0x4973f715u * y;
    result ^= result >> SS_XSHIFT;
    return result;
}

static void seed_state(const uint32_t *entropy, int64_t n, uint64_t words[4]) {
    uint32_t pool[4], hash_const = 0x43b0d7e5u, state[8];
    int64_t i, s, d;
    for (i = 0; i < 4; i++) pool[i] = ss_hashmix(i < n ? entropy[i] : 0u, &hash_const);
    for (s = 0; s < 4; s++)
        for (d = 0; d < 4; d++)
            if (s != d) pool[d] = ss_mix(pool[d], ss_hashmix(pool[s], &hash_const));
    for (s = 4; s < n; s++)
        for (d = 0; d < 4; d++) pool[d] = ss_mix(pool[d], ss_hashmix(entropy[s], &hash_const));
    hash_const = 0x8b51f9ddu;
    for (i = 0; i < 8; i++) {
        uint32_t value = pool[i % 4] ^ hash_const;
        hash_const *= 0x58f38dedu;
        value *= hash_const;
        value ^= value >> SS_XSHIFT;
        state[i] = value;
    }
    for (i = 0; i < 4; i++) words[i] = (uint64_t)state[2 * i] | ((uint64_t)state[2 * i + 1] << 32);
}

#ifdef __SIZEOF_INT128__
typedef struct { __uint128_t state, inc; int has_uint32; uint32_t uinteger; } pcg64_t;
#define PCG_MULTIPLIER (((__uint128_t)0x2360ED051FC65DA4ULL << 64) + 0x4385DF649FCCF645ULL)

static uint64_t pcg64_next64(void *st) {
    pcg64_t *r = (pcg64_t *)st;
    uint64_t high, low;
    unsigned rot;
    r->state = r->state * PCG_MULTIPLIER + r->inc;
    high = (uint64_t)(r->state >> 64);
    low = (uint64_t)r->state;
    rot = (unsigned)(r->state >> 122);
    high ^= low;
    return (high >> rot) | (high << ((-rot) & 63));
}

static uint32_t pcg64_next32(void *st) {
    pcg64_t *r = (pcg64_t *)st;
    uint64_t next;
    if (r->has_uint32) {
        r->has_uint32 = 0;
        return r->uinteger;
    }
    next = pcg64_next64(st);
    r->has_uint32 = 1;
    r->uinteger = (uint32_t)(next >> 32);
    return (uint32_t)(next & 0xffffffffu);
}

static double pcg64_next_double(void *st) {
    return (double)(pcg64_next64(st) >> 11) * (1.0 / 9007199254740992.0);
}

/* The draws of interception_episode_draws from default_rng(seed), the seed given as
   its n 32-bit words; returns 1 (0: not built with 128-bit integers, nothing drawn). */
int interception_seeded_draws(const uint32_t *entropy, int64_t n, int64_t frames, double *out) {
    uint64_t words[4];
    pcg64_t rng;
    bitgen_t g;
    seed_state(entropy, n, words);
    rng.state = 0;
    rng.inc = ((((__uint128_t)words[2] << 64) + words[3]) << 1) | 1u;
    rng.has_uint32 = 0;
    rng.uinteger = 0;
    g.state = &rng;
    g.next_uint64 = pcg64_next64;
    g.next_uint32 = pcg64_next32;
    g.next_double = pcg64_next_double;
    g.next_raw = pcg64_next64;
    pcg64_next64(&rng);
    rng.state += ((__uint128_t)words[0] << 64) + words[1];
    pcg64_next64(&rng);
    interception_episode_draws(&g, frames, out);
    return 1;
}
#else
int interception_seeded_draws(const uint32_t *entropy, int64_t n, int64_t frames, double *out) {
    return 0;
}
#endif

/* The same for a seed below 2^64: its one or two words. */
int interception_seeded_draws64(uint64_t seed, int64_t frames, double *out) {
    uint32_t entropy[2] = {(uint32_t)seed, (uint32_t)(seed >> 32)};
    return interception_seeded_draws(entropy, seed >> 32 ? 2 : 1, frames, out);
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
        library = ctypes.CDLL(str(path))
    except OSError:
        return None
    function = library.interception_episode_draws
    function.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_void_p]
    function.restype = None
    seeded = library.interception_seeded_draws
    seeded.argtypes = [ctypes.c_void_p, ctypes.c_int64, ctypes.c_int64, ctypes.c_void_p]
    seeded.restype = ctypes.c_int
    function.seeded = seeded
    seeded64 = library.interception_seeded_draws64
    seeded64.argtypes = [ctypes.c_uint64, ctypes.c_int64, ctypes.c_void_p]
    seeded64.restype = ctypes.c_int
    function.seeded64 = seeded64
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


def seeded_draws(seed, frames, out):
    """Fill ``out`` as :func:`episode_draws` does from ``np.random.default_rng(seed)``,
    the Generator too made in C (numpy's ``SeedSequence`` and ``PCG64``, the same
    algorithms: the same numbers, bit for bit), for a whole number seed >= 0; False
    (nothing drawn) for another seed (None, a SeedSequence, a Generator...) or
    without the C library. Making the Generator in numpy takes most of an episode's draws."""
    function = native()
    if function is None or isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        return False
    seed = int(seed)
    if seed < 1 << 64:
        return bool(function.seeded64(seed, int(frames), out.ctypes.data))
    # SeedSequence's words of the seed: 32 bits each, the least significant first
    entropy = np.frombuffer(seed.to_bytes(4 * -(-seed.bit_length() // 32), "little"), "<u4").astype(np.uint32)
    return bool(function.seeded(entropy.ctypes.data, entropy.size, int(frames), out.ctypes.data))
