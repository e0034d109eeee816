"""InterceptionController's call path (one vector through a casadi buffer, the
outputs' common subexpressions once, the straight walker's policy without the
arc) against the policy Function called plainly with its scalar arguments:
the same numbers, bit for bit, over sequences of calls."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples

from interception import ControllerConfig, InterceptionController, build
from interception.control import policy
from interception.control.controller import Command, _vector

ENGINES = ["vm"] + (["compiled"] if build.compiler() else [])
CONFIGS = [ControllerConfig(), ControllerConfig(labels="paper", prediction="paper", horizon_mode="fixed"),
           ControllerConfig(goal="person", horizon_mode="continuous", a_max=1.0, alpha_max=2.0,
                            allow_reverse=False)]

# exact zeros of both signs, where a simplified expression could differ from the full one by its sign
signed = st.one_of(st.sampled_from([0.0, -0.0]), st.floats(-8.0, 8.0))
step = st.tuples(signed, signed, st.one_of(st.sampled_from([0.0, -0.0]), st.floats(-2.0, 2.0)),
                 st.one_of(st.sampled_from([0.0, -0.0]), st.floats(-2.0, 2.0)), st.floats(0.0, 1.0),
                 st.booleans(), st.floats(0.0, 1.5),
                 st.one_of(st.just(1e9), st.sampled_from([0.0, -0.0]), st.floats(-math.pi, math.pi)),
                 st.one_of(st.sampled_from([0.0, -0.0]), st.floats(-1.0, 1.0)), st.floats(0.0, 0.5), st.floats(0.0, 1.0))


def reference(config):
    """The command of each call from the policy Function's plain call, carrying the
    previous command and the latched stop as the controller does."""
    function = policy.policy(config.labels, config.prediction, config.goal, config.horizon_mode)
    parameters = InterceptionController(config).parameters
    last, stopped = (0.0, 0.0), 0.0

    def call(xi1, xi2, vx, vy, age, confirmed, sigma_pos, aim, omega_t, sigma_r, sigma_c):
        nonlocal last, stopped
        out = [float(o) for o in function(xi1, xi2, vx, vy, *last, stopped, age, float(confirmed), sigma_pos,
                                          sigma_r, sigma_c, *parameters, aim, omega_t)]
        last, stopped = (out[0], out[1]), float(out[2] == policy.STOP)
        return out
    return call


def same(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.array_equal(a, b, equal_nan=True) and np.array_equal(np.signbit(a), np.signbit(b))


@pytest.mark.parametrize("engine", ENGINES)
@pytest.mark.parametrize("config", CONFIGS, ids=["default", "paper-fixed", "person-continuous-limits"])
@settings(max_examples=examples(60), deadline=None)
@given(steps=st.lists(step, min_size=1, max_size=6))
def test_call_is_the_policy_bit_for_bit(engine, config, steps):
    controller = InterceptionController(config, engine=engine)
    want = reference(config)
    for xi1, xi2, vx, vy, age, confirmed, sigma_pos, aim, omega_t, sigma_r, sigma_c in steps:
        cmd = controller(xi1, xi2, vx, vy, track_age=age, track_confirmed=confirmed, sigma_pos=sigma_pos,
                         reacquire_bearing=aim, omega_t=omega_t, sigma_r=sigma_r, sigma_c=sigma_c)
        out = want(xi1, xi2, vx, vy, age, confirmed, sigma_pos, aim, omega_t, sigma_r, sigma_c)
        assert type(cmd) is Command
        assert cmd.mode == policy.MODES[int(out[2])]
        assert same([cmd.v, cmd.omega, *cmd[3:]], [out[0], out[1], *out[3:]])
        assert controller._stopped == (cmd.mode == "stop")


def test_straight_walker_skips_the_arc():
    """omega_t = 0 selects the goal of eq. (8) exactly: the Function the call then
    evaluates (the policy without the turn) is a fraction of the full policy's."""
    c = ControllerConfig()
    full = policy.policy(c.labels, c.policy_prediction, c.goal, c.horizon_mode)
    straight = policy.policy(c.labels, c.policy_prediction, c.goal, c.horizon_mode, turning=False)
    assert _vector(straight).n_instructions() < _vector(full).n_instructions() / 4


VARIANTS = [(labels, prediction, goal, horizon) for labels in policy.LABELS for prediction in policy.PREDICTIONS
            for goal in policy.GOALS for horizon in policy.HORIZONS]


@settings(max_examples=examples(40), deadline=None)
@given(st.sampled_from(VARIANTS), st.lists(step, min_size=8, max_size=8), st.sampled_from([0.0, -0.0]))
def test_the_policy_without_the_turn_is_the_full_policy_at_zero_turn_rate_bit_for_bit(variant, steps, zero):
    """policy(turning=False) against the full policy at omega_t = +0.0 and -0.0:
    every output, bit for bit (the sign of a zero too), at inputs with zeros of both signs."""
    full, straight = policy.policy(*variant), policy.policy(*variant, turning=False)
    parameters = InterceptionController(ControllerConfig()).parameters
    for xi1, xi2, vx, vy, age, confirmed, sigma_pos, aim, _, sigma_r, sigma_c in steps:
        args = (xi1, xi2, vx, vy, 0.3, -0.0, 0.0, age, float(confirmed), sigma_pos, sigma_r, sigma_c, *parameters,
                aim)
        want = [float(o) for o in full(*args, zero)]
        assert same([float(o) for o in straight(*args, 0.7)], want)  # its omega_t ignored