"""The runtime controller: eq. (14) against the paper's printed form, and the
policy's guarantees (limits, stop, finiteness) for any finite input."""

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples

from derivations import control as ctl
from derivations.symbols import alpha, e, k1, k2, sigma, theta_e, vt_norm
from interception import ControllerConfig, InterceptionController, control_law

# The paper's eq. (14) as printed, evaluated by mpmath: an independent reference.
_paper = sp.lambdify((e, alpha, theta_e, sigma, vt_norm, k1, k2),
                     [ctl.paper_law["v"], ctl.paper_law["omega"]], "mpmath")
_limit_omega = sp.lambdify((e, theta_e, sigma, vt_norm, k1, k2),
                           sp.limit(ctl.paper_law["omega"], alpha, 0), "mpmath")

angles = st.floats(-math.pi, math.pi)
finite = st.floats(-1e3, 1e3)


@settings(max_examples=examples(200))
@given(e_=st.floats(0, 50), a=angles, th=angles, s=angles, vt=st.floats(0, 3),
       g1=st.floats(0.01, 10), g2=st.floats(0.01, 10))
def test_control_law_is_the_printed_eq_14(e_, a, th, s, vt, g1, g2):
    v, omega = control_law(e_, a, th, s, vt, g1, g2)
    assert isinstance(v, float) and isinstance(omega, float)
    if a == 0.0:
        ref_v, ref_omega = float(_paper(e_, 1e-300, th, s, vt, g1, g2)[0]), float(_limit_omega(e_, th, s, vt, g1, g2))
    else:
        ref_v, ref_omega = (float(x) for x in _paper(e_, a, th, s, vt, g1, g2))
    scale = 1 + abs(ref_v) + abs(ref_omega)
    assert abs(v - ref_v) <= 1e-12 * scale
    assert abs(omega - ref_omega) <= 1e-12 * scale


def test_control_law_on_arrays_broadcasts():
    a = np.linspace(-3, 3, 7)
    v, omega = control_law(2.0, a, 0.3, 0.0, 1.0, 0.5, 2.0)
    assert v.shape == omega.shape == (7,)
    for i, ai in enumerate(a):
        assert (v[i], omega[i]) == pytest.approx(control_law(2.0, float(ai), 0.3, 0.0, 1.0, 0.5, 2.0), rel=1e-14)
    v, omega = control_law(np.ones((2, 3)), np.zeros((2, 1)), 0.1, 0.2, 0.3, 1.0, 1.0)
    assert v.shape == (2, 3)


@pytest.mark.parametrize("name,index,value", [
    ("e", 0, -1.0), ("alpha", 1, math.nan), ("theta_e", 2, math.inf), ("sigma", 3, -math.inf),
    ("vt_norm", 4, -0.1), ("k1", 5, 0.0), ("k2", 6, -2.0),
])
def test_control_law_rejects_bad_input(name, index, value):
    args = [1.0, 0.1, 0.2, 0.3, 1.0, 0.5, 2.0]
    args[index] = value
    with pytest.raises(ValueError, match=name):
        control_law(*args)


@pytest.mark.parametrize("field,value", [
    ("k1", 0.0), ("k2", -1.0), ("v_max", math.nan), ("omega_max", math.inf), ("d_stop", 0.0),
    ("T", 0.0), ("horizon", -1), ("horizon", 2.5), ("beta", 4.0), ("e_switch", -0.1),
    ("labels", "other"), ("goal", "other"), ("horizon_mode", "other"), ("v_plan", 0.0), ("tau_max", -1.0),
])
def test_config_rejects_bad_values(field, value):
    with pytest.raises(ValueError, match=field):
        ControllerConfig(**{field: value})


@pytest.mark.parametrize("config", [
    ControllerConfig(),
    ControllerConfig(goal="person", horizon_mode="fixed", horizon=50),
    ControllerConfig(labels="paper", prediction="paper"),
    ControllerConfig(predict=False),
])
@settings(max_examples=examples(150))
@given(xi1=finite, xi2=finite, vx=st.floats(-5, 5), vy=st.floats(-5, 5))
def test_commands_are_finite_and_within_limits(config, xi1, xi2, vx, vy):
    cmd = InterceptionController(config)(xi1, xi2, vx, vy)
    values = np.array(cmd[:2] + cmd[3:])
    assert np.all(np.isfinite(values)), cmd
    assert abs(cmd.v) <= config.v_max * (1 + 1e-12)
    assert abs(cmd.omega) <= config.omega_max * (1 + 1e-12)
    assert 0 < cmd.saturation <= 1


@pytest.mark.parametrize("state", [(0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 1.0, 0.0), (1e-300, 0.0, 0.0, 0.0),
                                   (5.0, 0.0, 0.0, 0.0), (-5.0, 0.0, -1.2, 0.0), (0.0, 3.0, 0.0, -1e-12)])
def test_singular_inputs_give_finite_commands(state):
    for config in (ControllerConfig(), ControllerConfig(goal="person", horizon_mode="fixed")):
        cmd = InterceptionController(config)(*state)
        assert all(math.isfinite(x) for x in cmd[:2] + cmd[3:]), cmd


@settings(max_examples=examples(100))
@given(r=st.floats(0.0, 1.05), b=angles, vx=st.floats(-2, 2), vy=st.floats(-2, 2))
def test_safety_stop_halts_and_turns_to_face_the_person(r, b, vx, vy):
    config = ControllerConfig()
    x, y = r * math.cos(b), r * math.sin(b)
    cmd = InterceptionController(config)(x, y, vx, vy)
    assert cmd.mode == "stop"
    assert cmd.v == 0.0
    # The bearing the controller sees is that of (x, y): for a denormal r one of them
    # rounds to 0 (r = 5e-324, b = 0.5 gives y = 0, bearing 0, and no turn is right).
    seen = math.atan2(y, x)
    if math.hypot(x, y) > 0 and abs(seen) > 1e-9:  # d bearing / dt = -omega: the turn reduces |bearing|
        assert np.sign(cmd.omega) == np.sign(seen)


def test_approach_far_away_drives_at_the_limit():
    cmd = InterceptionController()(8.0, 1.0, -1.0, 0.0)
    assert cmd.mode == "approach"
    assert max(abs(cmd.v) / 1.0, abs(cmd.omega) / 1.5) == pytest.approx(1.0)


def test_no_prediction_aims_at_the_current_target():
    moving = InterceptionController(ControllerConfig(predict=False, goal="person"))(5.0, 2.0, 0.0, -1.2)
    standing = InterceptionController(ControllerConfig(predict=False, goal="person"))(5.0, 2.0, 0.0, 0.0)
    assert moving.horizon == 0.0
    assert moving.e == pytest.approx(math.hypot(5.0, 2.0)) == standing.e


def test_time_to_go_goal_is_where_the_person_will_be():
    """With the time-to-go horizon and the person as goal, a robot at v_plan
    driving straight at the goal covers e in exactly the horizon."""
    config = ControllerConfig(goal="person")
    cmd = InterceptionController(config)(6.0, 4.0, -1.0, -0.5)
    assert 0 < cmd.horizon < config.tau_max
    assert cmd.e == pytest.approx(config.v_plan * cmd.horizon, rel=1e-9)


def test_the_stop_is_latched_until_reset():
    """Once stopped in front of the person, a noisy estimate that puts them back
    outside the stop band does not set the robot moving; reset() releases it."""
    ctrl = InterceptionController()
    assert ctrl(1.0, 0.1, 0.0, 0.0).mode == "stop"
    later = ctrl(3.0, 0.5, 0.0, 0.0)
    assert later.mode == "stop" and later.v == 0.0 and np.sign(later.omega) == np.sign(0.5)
    ctrl.reset()
    assert ctrl(3.0, 0.5, 0.0, 0.0).mode == "approach"


def test_fresh_track_is_one_constant():
    """A fresh, confirmed track with no aim is written once (controller.FRESH_TRACK): the
    controller's defaults, the interceptors', perfect sensing's in the readable loop,
    and the batch engine's perfect-sensing path (its recorded track) all are it."""
    import inspect

    from interception.control import controller
    from interception.simulation import simulation
    from interception.simulation import scenarios
    from interception.batch import batch
    from interception.interceptors import interface

    defaults = {n: p.default for n, p in inspect.signature(controller.InterceptionController.__call__).parameters.items()
                if n in controller.FRESH_TRACK}
    assert defaults == controller.FRESH_TRACK
    assert interface.FRESH_TRACK is controller.FRESH_TRACK
    assert simulation.PerfectSensing().track() == controller.FRESH_TRACK
    scenario = scenarios.get("straight").replace(duration=0.2)
    [episode] = batch.run_batch([(scenario, None, True)], rows=True)
    fresh = [controller.FRESH_TRACK[n] for n in ("track_age", "track_confirmed", "sigma_pos", "sigma_r", "sigma_c")]
    assert (episode.track == fresh).all()


@pytest.mark.parametrize("speed", [0.1, 0.199, 0.201, 1.2])
@pytest.mark.parametrize("omega_t", [0.0, 0.4])
def test_slow_walker_switch_is_one_helper(speed, omega_t):
    """The error coordinates with the slow-walker switch (eqs. 10-12, line of sight below
    v_walk_min) of the straight and the turning goal are ``policy.walking_or_sight``'s:
    with the goal at the person (horizon 0), the policy's outputs equal the helper's."""
    import casadi as ca

    from interception import generated as G
    from interception.control import policy

    c = ControllerConfig(goal="person", horizon_mode="fixed", horizon=0, beta=0.7)
    xi, heading = (3.0, -1.5), 2.0
    v = (speed * math.cos(heading), speed * math.sin(heading))
    cmd = InterceptionController(c)(*xi, *v, omega_t=omega_t)
    syms = [ca.SX.sym(n) for n in ("x1", "x2", "w1", "w2")]
    f = ca.Function("h", syms, list(policy.walking_or_sight(G.error_coordinates, *syms, c.beta, c.v_walk_min)))
    want = [float(o) for o in f(*xi, *v)]
    assert [cmd.e, cmd.alpha, cmd.theta_e, cmd.sigma, cmd.vt_norm] == pytest.approx(want, abs=1e-12)
