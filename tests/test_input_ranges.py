"""Finite in, finite out: every finite input of the controller gives a finite
command or a ValueError naming the argument and its physical range, over the
whole float range; the configuration's brake message names T."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from interception import ControllerConfig, InterceptionController
from interception.control.controller import MAX_POSITION, MAX_SPEED

#: Every float, the extremes included (and inf and nan, which must be refused too); each
#: input also drawn from its range alone, so that many examples are accepted ones.
anything = st.floats(allow_nan=True, allow_infinity=True)
#: The variants of the policy: each is a different generated function.
VARIANTS = [
    ControllerConfig(),
    ControllerConfig(labels="paper"),
    ControllerConfig(prediction="paper", horizon_mode="fixed"),
    ControllerConfig(goal="person"),
    ControllerConfig(predict=False),
    ControllerConfig(beta=math.pi, horizon_mode="fixed", horizon=500),
]
NAMES = ("xi1", "xi2", "vtx_R", "vty_R")


@pytest.mark.parametrize("state, name", [
    ((1e308, 1e308, 0, 0), "xi1"),  # gave v = nan
    ((3, 4, 1e300, 0), "vtx_R"),  # gave v = omega = nan
    ((-1e308, 5e307, 1e308, -1e308), "xi1"),
    ((0, 0, 0, -21.0), "vty_R"),
    ((0, 10000.5, 0, 0), "xi2"),
])
def test_the_reported_inputs_are_refused_with_their_range(state, name):
    bound = "10000 m" if name.startswith("xi") else "20 m/s"
    with pytest.raises(ValueError, match=rf"^{name} must be a finite number with \|{name}\| <= {bound}, got "):
        InterceptionController()(*state)


in_range = st.tuples(*[st.floats(-b, b) for b in (MAX_POSITION, MAX_POSITION, MAX_SPEED, MAX_SPEED)])


def check_call(controller, state):
    """A ValueError naming the first input outside its range, or a finite command within the limits."""
    bounds = (MAX_POSITION, MAX_POSITION, MAX_SPEED, MAX_SPEED)
    outside = [n for n, x, b in zip(NAMES, state, bounds) if not abs(x) <= b]
    if outside:
        with pytest.raises(ValueError, match=rf"^{outside[0]} must be a finite number with \|{outside[0]}\| <= "):
            controller(*state)
        return
    cmd = controller(*state)
    values = np.array([x for x in cmd if not isinstance(x, str)], float)
    assert np.all(np.isfinite(values)), (state, cmd)
    c = controller.config
    assert abs(cmd.v) <= c.v_max * (1 + 1e-12) and abs(cmd.omega) <= c.omega_max * (1 + 1e-12)


@settings(max_examples=300)
@given(state=st.tuples(anything, anything, anything, anything), variant=st.sampled_from(range(len(VARIANTS))))
def test_every_float_gives_a_finite_command_or_names_its_range(state, variant):
    check_call(InterceptionController(VARIANTS[variant]), state)


@settings(max_examples=500)
@given(state=in_range, previous=in_range, variant=st.sampled_from(range(len(VARIANTS))))
def test_every_input_in_range_gives_a_finite_command(state, previous, variant):
    """After any valid call (which sets the previous command and the stop latch)."""
    controller = InterceptionController(VARIANTS[variant])
    controller(*previous)
    check_call(controller, state)


@settings(max_examples=200)
@given(state=st.tuples(*[st.sampled_from([0.0, -0.0, 5e-324, -5e-324, 1e-300, 1e-150, MAX_POSITION, -MAX_POSITION])
                         for _ in range(2)],
                       *[st.sampled_from([0.0, -0.0, 5e-324, 1e-300, MAX_SPEED, -MAX_SPEED, 1e-8])
                         for _ in range(2)]),
       variant=st.sampled_from(range(len(VARIANTS))))
def test_the_edges_of_the_ranges_give_finite_commands(state, variant):
    """Zeros, subnormals and the bounds themselves, where a formula is most likely to divide by zero."""
    cmd = InterceptionController(VARIANTS[variant])(*state)
    assert np.all(np.isfinite([x for x in cmd if not isinstance(x, str)])), (state, cmd)


@pytest.mark.parametrize("T, brake", [(1.0, 3.0), (0.02, 60.0), (0.5, 2.0)])
def test_the_brake_message_names_brake_and_T(T, brake):
    """It said "brake must be ... < 1, got 3.0" for T = 1: the constraint is on brake T."""
    with pytest.raises(ValueError, match=rf"^brake T must be < 1 \(brake {brake:g} 1/s, T {T:g} s give "
                                         rf"{brake * T:g}\)"):
        ControllerConfig(T=T, brake=brake)
    ControllerConfig(T=T, brake=0.99 / T)  # just inside: accepted
