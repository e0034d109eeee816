"""Calling generated casadi functions with floats or numpy arrays.

Scalars in give floats out. Arrays are broadcast against each other and
evaluated in one ``Function.map`` call (much faster than a Python loop or
casadi's implicit column repetition); the outputs have the broadcast shape.
"""

import functools
import threading

import numpy as np

from interception import generated


@functools.lru_cache(maxsize=64)
def _mapped(name, count):
    return generated.load(name).map(count)


_LOCAL = threading.local()  # each thread its own buffers: a shared one would mix concurrent calls


class _Scalar:
    """A generated function of scalars evaluated in place on two numpy arrays
    (casadi's ``FunctionBuffer``): a plain call converts every argument and
    result, ten times the evaluation of the small functions here."""

    def __init__(self, fn):
        self.args, self.res = np.zeros(fn.n_in()), np.zeros(fn.n_out())
        self._buffer, self._evaluate = fn.buffer()
        for i in range(fn.n_in()):
            self._buffer.set_arg(i, memoryview(self.args[i:i + 1]))
        for i in range(fn.n_out()):
            self._buffer.set_res(i, memoryview(self.res[i:i + 1]))

    def __call__(self, args):
        self.args[:] = args
        self._evaluate()
        return tuple(self.res.tolist())


def _scalar(name, fn):
    """The buffered call of ``fn`` in this thread, or None if it is not of scalars alone."""
    cache = getattr(_LOCAL, "scalar", None)
    if cache is None:
        cache = _LOCAL.scalar = {}
    if name not in cache:
        scalars = all(fn.nnz_in(i) == 1 for i in range(fn.n_in())) and \
            all(fn.nnz_out(i) == 1 and fn.numel_out(i) == 1 for i in range(fn.n_out()))
        cache[name] = _Scalar(fn) if scalars else None
    return cache[name]


def evaluate(name, *args):
    """Evaluate the generated function ``name``; returns a tuple of its outputs."""
    fn = generated.load(name)
    if fn.n_in() != len(args):
        raise TypeError(f"{name} takes {fn.n_in()} arguments ({', '.join(fn.name_in())}), got {len(args)}")
    if all(isinstance(a, (float, int)) for a in args):
        call = _scalar(name, fn)
        if call is not None:
            return call(args)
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
