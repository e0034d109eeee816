"""A person whose turn fades: the prediction along a spiral of decaying curvature.

The coordinated-turn walker (``derivations/turning.py``) turns at omega_t for
ever, so that a long horizon predicts a full circle; people turn for a while
and then walk on. Here the turn rate decays at the rate lambda (1/s):

    omega(u) = omega_t exp(-lambda u),

so that the heading turns by phi(u) = omega_t u F(lambda u) in u seconds,
F(z) = (1 - exp(-z)) / z (F(0) = 1: lambda = 0 is the coordinated turn; the
total turn is omega_t / lambda). The speed is constant, the velocity in F_R
after u is R(phi(u)) v_t^R, and the position

    p(tau) = xi + int_0^tau R(phi(u)) du v_t^R

has no closed form (a Fresnel-type integral). It is written with a fixed
N-point Gauss-Legendre rule on [0, tau], as the increment over eq. (8):

    p(tau) = xi + tau v_t^R + tau / 2 sum_i w_i (R(phi(u_i)) - I) v_t^R,

so that for omega_t = 0 (phi = 0, R - I = 0 exactly) it is eq. (8) to the
last bit, not in the limit. A point fixed in the person's walking frame (the
stand-off point s, offset r = s - xi) turns with them: s(tau) = p(tau) +
R(phi(tau)) r, with the velocity R(phi) v_t^R + omega(tau) J R(phi) r.
"""

import numpy as np
import sympy as sp

from . import kinematics as kin
from .symbols import rotation, tau, vR1, vR2
from .turning import omega_t

#: The rate at which the turn fades, 1/s (0: the coordinated turn).
fade_rate = sp.Symbol("lambda_turn", nonnegative=True)
#: Gauss-Legendre nodes of the quadrature.
NODES = 8


class fade(sp.Function):
    """F(z) = (1 - exp(-z)) / z, with F(0) = 1: the mean of exp(-lambda u) over
    [0, tau] for z = lambda tau.

    Printed for casadi (``_pythoncode``) as -expm1(-z) / z (no cancellation),
    and with its Taylor polynomial near 0, where that is 0/0 (the polynomial
    to z^6 is exact to z^7 / 8! < 2.5e-19 for z < 0.01), the argument
    guarded, since casadi evaluates both branches.
    """

    @classmethod
    def eval(cls, z):
        if z.is_zero:
            return sp.S.One

    def closed_form(self):
        z = self.args[0]
        return (1 - sp.exp(-z)) / z

    def fdiff(self, argindex=1):
        z = self.args[0]
        return (sp.exp(-z) - fade(z)) / z

    @staticmethod
    def series_text(z, terms=7):
        # sum_{k>=0} (-z)^k / (k+1)!
        return " + ".join(f"({(-1) ** k}/{sp.factorial(k + 1)})*({z})**{k}" for k in range(terms))

    def _pythoncode(self, printer):
        z = printer._print(self.args[0])
        small = f"fabs({z}) < 0.01"
        safe = f"if_else({small}, 1, {z})"
        return f"if_else({small}, {self.series_text(z)}, -expm1(-({safe}))/({safe}))"

    def _mpmathcode(self, printer):
        z = printer._print(self.args[0])
        series = " + ".join(f"mpf({(-1) ** k})/mpf({sp.factorial(k + 1)})*({z})**{k}" for k in range(20))
        return f"(({series}) if fabs({z}) < mpf('1e-3') else (1 - exp(-({z})))/({z}))"


def heading_change(u):
    """phi(u) = omega_t u F(lambda u): the turn of the person's heading after u s,
    the integral of omega_t exp(-lambda s) over [0, u] in closed form."""
    return omega_t * u * fade(fade_rate * u)


#: The turn rate after tau, the derivative of heading_change.
turn_rate_after = omega_t * sp.exp(-fade_rate * tau)
assert sp.simplify(sp.diff(heading_change(tau).replace(fade, lambda z: (1 - sp.exp(-z)) / z), tau)
                   - turn_rate_after) == 0


def _rotation_minus_identity(phi):
    """R(phi) - I, with cos(phi) - 1 written as -2 sin^2(phi / 2) (no cancellation near 0)."""
    c = -2 * sp.sin(phi / 2) ** 2
    return sp.Matrix([[c, -sp.sin(phi)], [sp.sin(phi), c]])


_nodes, _weights = np.polynomial.legendre.leggauss(NODES)
_vR = sp.Matrix([vR1, vR2])
_increment = sp.zeros(2, 1)
for _x, _w in zip(_nodes, _weights):
    _u = tau * (1 + sp.Float(float(_x), 17)) / 2
    _increment += sp.Float(float(_w), 17) * _rotation_minus_identity(heading_change(_u)) * _vR
#: The person after tau along the fading turn, in the current F_R.
predicted_position = kin.xi + tau * _vR + tau / 2 * _increment
_turned = rotation(heading_change(tau))
#: The person's velocity after tau.
predicted_velocity = _turned * _vR

s1, s2 = sp.symbols("s1 s2", real=True)
_offset = sp.Matrix([s1, s2]) - kin.xi
_J = sp.Matrix([[0, -1], [1, 0]])
#: The stand-off point s (fixed in the walking frame) after tau, and its velocity.
standoff_position = predicted_position + _turned * _offset
standoff_velocity = predicted_velocity + turn_rate_after * _J * _turned * _offset
