"""Timings of the foundation, side by side in one run (run by hand: `make bench`).

* control_law per call, scalar floats in and out;
* control_law on a 10^5-element array (one Function.map call);
* one 20 s closed-loop episode at 50 Hz (perfect sensing, the readable loop);
* for scale, the generated casadi call without the Python wrapper, and eq. (14)
  lambdified from the derivation to numpy on the same array (a yardstick).

These machines are noisy: compare the ratios printed at the end, not absolute times.
"""

import numpy as np
from timing import best

from interception.simulation import simulation
from interception.simulation import scenarios
from interception import control_law, generated
from interception.people.walkers import StraightWalker


def numpy_law():
    """Eq. (14) from the derivation, lambdified to numpy: a yardstick for the casadi map."""
    import sympy as sp

    from derivations import control
    from derivations.symbols import alpha, e, k1, k2, sigma, theta_e, vt_norm

    return sp.lambdify((e, alpha, theta_e, sigma, vt_norm, k1, k2), [control.law["v"], control.law["omega"]], "numpy")


def main():
    rng = np.random.default_rng(0)
    n = 100_000
    args = (rng.uniform(0, 10, n), rng.uniform(-3, 3, n), rng.uniform(-3, 3, n), rng.uniform(-3, 3, n),
            rng.uniform(0, 1.5, n), 0.5, 2.0)
    raw = generated.control_law

    numpy_eq14 = numpy_law()

    control_law(*(a[:10] if isinstance(a, np.ndarray) else a for a in args))  # warm the map cache
    control_law(*args)
    # A person walking away, so that the episode runs the full 20 s.
    scenario = scenarios.get(scenarios.DEFAULT).replace(walker=StraightWalker(start=(20.0, 5.0), heading=0.0))
    rows = [
        ("control_law, scalar call", best(lambda: control_law(2.0, 0.3, -0.2, 0.1, 1.2, 0.5, 2.0), number=2000)),
        ("generated.control_law, raw casadi call", best(lambda: raw(2.0, 0.3, -0.2, 0.1, 1.2, 0.5, 2.0), number=2000)),
        ("control_law, 1e5-element array", best(lambda: control_law(*args), repeat=5)),
        ("eq. (14) lambdified to numpy, 1e5 array", best(lambda: numpy_eq14(*args), repeat=5)),
        ("closed-loop episode, 20 s at 50 Hz", best(lambda: simulation.simulate(scenario, duration=20.0), repeat=3)),
    ]
    print(f"{'what':48s} {'best':>12s} {'median':>12s}")
    for name, (b, m) in rows:
        print(f"{name:48s} {b * 1e6:10.1f} us {m * 1e6:10.1f} us")
    scalar, array, episode = rows[0][1][0], rows[2][1][0], rows[4][1][0]
    print()
    print(f"array per element / scalar call:          {array / n / scalar:.4f}")
    print(f"scalar call / raw casadi call:            {scalar / rows[1][1][0]:.2f}")
    print(f"array via casadi / numpy yardstick:       {array / rows[3][1][0]:.2f}")
    steps = int(round(20.0 / scenario.controller.T))
    print(f"episode per control step / scalar call:   {episode / steps / scalar:.2f}  "
          f"({episode / steps * 1e6:.0f} us per step)")


if __name__ == "__main__":
    main()
