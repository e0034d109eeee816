"""Calling generated casadi functions with floats or numpy arrays.

Scalars in give floats out. Arrays are broadcast against each other and
evaluated in one ``Function.map`` call (much faster than a Python loop or
casadi's implicit column repetition); the outputs have the broadcast shape.
"""

import functools

import numpy as np

from interception import generated


@functools.lru_cache(maxsize=64)
def _mapped(name, count):
    return generated.load(name).map(count)


def evaluate(name, *args):
    """Evaluate the generated function ``name``; returns a tuple of its outputs."""
    fn = generated.load(name)
    if fn.n_in() != len(args):
        raise TypeError(f"{name} takes {fn.n_in()} arguments ({', '.join(fn.name_in())}), got {len(args)}")
    if all(isinstance(a, (float, int)) for a in args):
        return tuple(float(o) for o in fn.call([float(a) for a in args]))
    arrays = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in args))
    shape = arrays[0].shape
    if shape == ():
        return tuple(float(o) for o in fn.call([float(a) for a in arrays]))
    count = int(np.prod(shape))
    if count == 0:
        return tuple(np.empty(shape) for _ in range(fn.n_out()))
    out = _mapped(name, count)(*(a.reshape(1, count) for a in arrays))
    out = out if isinstance(out, tuple) else (out,)
    return tuple(np.asarray(o).reshape(shape) for o in out)
