"""How much V of eq. (17) can grow over a sample while a rate limit shapes the commands.

The acceleration limits (``a_max``, ``alpha_max``) move (v, omega) towards the
command of eq. (14) by at most a_max T and alpha_max T per sample: they are
not a common factor, so the saturation lemma (V_dot scales with lambda) does
not apply and V can grow. What still holds follows from eq. (18), first line,
being linear in the commands: V_dot = p v + q omega, with
p = -e cos(alpha) + (alpha + theta_e) sin(alpha) / e and q = -alpha
(``linear_residual`` is zero). Whatever the limits choose, the held commands
stay within |v| <= v_max, |omega| <= omega_max (they move between commands
that do), so along the held flow

    dV/ds = p v + q omega <= v_max |p| + omega_max |q| = ``growth_rate``,

and V(k+1) - V(k) <= T sup ``growth_rate`` over the errors reachable within T
(``sampled.reach``). Against the command of eq. (14), (v*, omega*), whose
rate lambda eq. (18) is <= 0, the change the limits make adds
p (v - v*) + q (omega - omega*) to the rate at the sample: ``deviation_rate``
bounds it by |p| |v - v*| + |q| |omega - omega*|.
"""

import sympy as sp

from . import lyapunov as lyap
from .symbols import alpha, e, omega, omega_max, theta_e, v, v_max

#: dV_dot/dv and dV_dot/domega of eq. (18), first line: V_dot = p v + q omega.
p = sp.diff(lyap.V_dot_open_loop, v)
q = sp.diff(lyap.V_dot_open_loop, omega)
#: Zero: eq. (18) is linear (and homogeneous) in the commands.
linear_residual = sp.expand(lyap.V_dot_open_loop - p * v - q * omega)
#: The largest V_dot over commands |v| <= v_max, |omega| <= omega_max, at errors (e, alpha, theta_e).
growth_rate = v_max * sp.Abs(p) + omega_max * sp.Abs(q)
#: Its arguments.
growth_args = (e, alpha, theta_e, v_max, omega_max)
#: How far a limited command is from eq. (14)'s: |v - v*| and |omega - omega*|.
dv, dw = sp.symbols("dv domega", nonnegative=True)
#: A bound on what the limits add to V_dot at the sample: V_dot = lambda eq. (18) + p dv + q domega.
deviation_rate = sp.Abs(p) * dv + sp.Abs(q) * dw
