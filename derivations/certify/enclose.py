"""Tight enclosures of a derived function over a box: the natural ball extension
intersected with the mean value form.

The natural extension (evaluate the expression on balls) overestimates by an
amount proportional to the box's width; the mean value form
f(c) + sum_i df/dx_i(X) (X_i - c_i), with the gradient enclosed by
forward-mode differentiation over arb (``derivations.arb.Dual``), by an
amount proportional to its square. Both contain the true range, so their
intersection does.
"""

import flint


def tight(fn, n, params=(), mean_value=True):
    """``g(*balls) -> arb``: fn's first output over the box, fn called as ``fn(*balls, *params)``.

    ``n`` is the number of box coordinates. The mean value form is tried only
    when the natural extension does not already prove ``g < 0``.
    """
    from derivations.arb import Dual  # the printed functions' own differentiation

    params = tuple(params)
    zero, one = flint.arb(0), flint.arb(1)

    def g(*xs):
        y = fn(*xs, *params)[0]
        if not mean_value or y < 0 or all(x.rad() == 0 for x in xs):
            return y
        c = [flint.arb(x.mid()) for x in xs]
        yc = fn(*c, *params)[0]
        duals = [Dual(x, [one if j == i else zero for j in range(n)]) for i, x in enumerate(xs)]
        d = fn(*duals, *params)[0]
        if d.d is None:
            return y
        mv = yc
        for di, x, ci in zip(d.d, xs, c):
            mv = mv + di * (x - ci)
        if not mv.is_finite():
            return y
        if not y.is_finite():
            return mv
        return y.intersection(mv)

    return g
