"""The interceptors: one interface, one envelope, each one intercepting within the limits."""

import casadi as ca
import numpy as np
from conftest import examples
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from interception.control import policy
from interception.simulation import simulation
from interception.simulation import scenarios
from interception import InterceptionController, interceptors
from interception.interceptors import interface, mpc

CLOSED_FORM = ("ours", "ours-no-prediction", "paper", "paper-no-prediction", "pursuit", "png", "impact-angle")


def _episode(name, scenario, perfect=True):
    spec = interceptors.get(name)
    options = {"realtime": False} if name == "mpc" else {}  # a test does not depend on the machine's load
    sensing = scenario.sensing(perfect)
    config = simulation.fitted_to_sensing(scenario.controller, sensing)
    return simulation.simulate(scenario, spec.configure(scenario.controller), sensing=sensing,
                               controller=spec.controller(config, **options))


def _parameters(config):
    return dict(zip(policy.PARAMETERS, InterceptionController(config).parameters))


@pytest.mark.parametrize("name", ["ours", "paper-no-prediction"])
def test_policy_through_the_interface_is_the_policy(name):
    """ours / paper wrapped in the envelope drive exactly as the InterceptionController does."""
    s = scenarios.get("sine-low")
    config = interceptors.get(name).configure(s.controller)
    reference = simulation.simulate(s, config, sensing=s.sensing())
    wrapped = _episode(name, s, perfect=False)
    np.testing.assert_allclose(wrapped.pose, reference.pose, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(wrapped.mode, reference.mode)


#: A fresh, confirmed track, known to the centimetre.
FRESH = {"track_age": 0.0, "track_confirmed": 1.0, "sigma_pos": 0.01, "sigma_r": 0.01, "sigma_c": 0.01}


@settings(max_examples=examples(200))
@given(xi1=st.floats(-12, 12), xi2=st.floats(-12, 12), vx=st.floats(-1.5, 1.5), vy=st.floats(-1.5, 1.5),
       v_prev=st.floats(0, 1), omega_prev=st.floats(-1.5, 1.5), stopped=st.booleans())
def test_the_envelope_once_more_leaves_the_policy_unchanged(xi1, xi2, vx, vy, v_prev, omega_prev, stopped):
    """The policy already is inside the envelope: on a fresh track, applying it
    again (the policy's halt as a law's own stop) changes nothing."""
    p = _parameters(scenarios.get("straight").controller)
    x = {"xi1": xi1, "xi2": xi2, "vtx_R": vx, "vty_R": vy, "v_prev": v_prev, "omega_prev": omega_prev,
         "stopped": float(stopped), **FRESH, **p}
    raw = policy.policy().call(x)
    halted = float(raw["mode"]) in (policy.STOP, policy.SETTLE)
    again = interface.envelope_function().call({**x, "v_raw": raw["v"], "omega_raw": raw["omega"],
                                                "mode_raw": policy.STOP if halted else policy.APPROACH})
    for n in ("v", "omega", "mode"):
        assert float(again[n]) == pytest.approx(float(raw[n]), abs=1e-12), n
    ours = interceptors.get("ours").function().call(x)
    for n in ("v", "omega", "mode"):
        assert float(ours[n]) == float(raw[n]), n


@settings(max_examples=examples(200))
@given(xi1=st.floats(-12, 12), xi2=st.floats(-12, 12), vx=st.floats(-1.5, 1.5), vy=st.floats(-1.5, 1.5),
       v_raw=st.floats(-50, 50), omega_raw=st.floats(-50, 50), stopped=st.booleans(),
       age=st.floats(0, 2), confirmed=st.booleans())
def test_envelope_bounds_any_command(xi1, xi2, vx, vy, v_raw, omega_raw, stopped, age, confirmed):
    """Whatever a law asks for: within the limits and the speed limit near the
    person, v = 0 in the stop band, once stopped, and on a track that is stale
    or unconfirmed (the track gate)."""
    c = scenarios.get("straight").controller
    x = {"xi1": xi1, "xi2": xi2, "vtx_R": vx, "vty_R": vy, "v_prev": 0.0, "omega_prev": 0.0,
         "stopped": float(stopped), "track_age": age, "track_confirmed": float(confirmed), "sigma_pos": 0.01,
         "sigma_r": 0.01, "sigma_c": 0.01, **_parameters(c)}
    out = interface.envelope_function().call({**x, "v_raw": v_raw, "omega_raw": omega_raw,
                                              "mode_raw": policy.APPROACH})
    v, omega, mode = (float(out[n]) for n in ("v", "omega", "mode"))
    distance = np.hypot(xi1, xi2)
    assert abs(v) <= c.v_max * (1 + 1e-12) and abs(omega) <= c.omega_max * (1 + 1e-12)
    assert abs(v) <= max(c.brake * (distance - c.d_stop), 1e-9) * (1 + 1e-12)
    trusted = confirmed and age < c.max_track_age
    in_band = distance <= c.d_stop + c.stop_margin + c.e_switch + c.v_max * c.T
    assert (mode == policy.STOP) == (stopped or (trusted and in_band))
    if in_band or stopped or not trusted:
        assert v == 0.0
    if not trusted and not stopped:
        assert mode == policy.REACQUIRE


def test_unknown_input_of_a_law_is_refused():
    law = ca.Function("bad", [ca.SX.sym("range_rate")], [0, 0, 0], ["range_rate"], ["v", "omega", "mode"])
    with pytest.raises(ValueError, match="range_rate"):
        interface.interceptor("bad", law)


def test_unknown_interceptor():
    with pytest.raises(ValueError, match="interceptor must be one of"):
        interceptors.get("lqr")


#: Whether the interceptor is meant to arrive from the specified angle (pursuit and PNG are not).
ANGLE = {"ours": True, "impact-angle": True, "mpc": True}


@pytest.mark.parametrize("name", CLOSED_FORM + ("mpc",))
@settings(max_examples=4)
@given(x=st.floats(-1.5, 1.5), y=st.floats(-1.5, 1.5), heading=st.floats(-0.5, 0.5))
def test_intercepts_the_straight_walker(name, x, y, heading):
    """From start poses near the scenario's: arrives (from the specified angle where the law aims
    for one), within the limits, and never closer than d_stop."""
    s = scenarios.get("straight").replace(robot_start=(x, y, heading), duration=20.0)
    ep = _episode(name, s)
    c = s.controller
    assert ep.metrics["arrived"], ep.metrics
    if ANGLE.get(name):
        assert ep.metrics["intercepted"], ep.metrics
    assert np.all(np.abs(ep.command[:, 0]) <= c.v_max * (1 + 1e-9))
    assert np.all(np.abs(ep.command[:, 1]) <= c.omega_max * (1 + 1e-9))
    assert ep.metrics["min_distance_m"] >= c.d_stop


def test_mpc_falls_back_to_stop_and_face_when_the_solver_fails():
    """Injected failures: every command is the stop-and-face fallback (v = 0, turning towards the person)."""
    s = scenarios.get("straight")
    ctrl = mpc.MPCController(s.controller, every=1, fail=lambda k: True)
    for xi in ((6.0, 3.0), (6.0, -3.0), (4.0, 0.5)):
        cmd = ctrl(xi[0], xi[1], 0.0, -1.2)
        assert cmd.v == 0.0
        assert np.sign(cmd.omega) == np.sign(np.arctan2(xi[1], xi[0]))
        assert abs(cmd.omega) <= s.controller.omega_max
    assert ctrl.failures == ctrl.fallbacks == 3
    ep = simulation.simulate(s, controller=mpc.MPCController(s.controller, fail=lambda k: True))
    assert not ep.metrics["arrived"]
    assert np.all(ep.command[:, 0] == 0.0)  # never moves towards the person
    np.testing.assert_array_equal(ep.pose[:, :2], np.zeros((len(ep.t), 2)))  # it stays where it started


def test_mpc_falls_back_when_late_and_recovers():
    """A solve that overruns its period (a clock that jumps 1 s per reading) is discarded."""
    ticks = iter(np.arange(0, 1000, 0.5))
    s = scenarios.get("straight")
    late = mpc.MPCController(s.controller, every=1, clock=lambda: next(ticks))
    cmd = late(6.0, 3.0, 0.0, -1.2)
    assert cmd.v == 0.0 and late.late == 1 and late.failures == 0
    ok = mpc.MPCController(s.controller, every=1, realtime=False)  # no wall clock in a test
    cmd = ok(6.0, 3.0, 0.0, -1.2)
    assert ok.fallbacks == 0 and cmd.v > 0 and abs(cmd.omega) <= s.controller.omega_max
    # failures at some solves only: the controller still arrives
    flaky = mpc.MPCController(s.controller, realtime=False, fail=lambda k: k % 3 == 0)
    ep = simulation.simulate(s, controller=flaky)
    assert ep.metrics["arrived"] and flaky.failures > 0
    assert ep.metrics["min_distance_m"] >= s.controller.d_stop


def test_mpc_solve_period_is_checked():
    with pytest.raises(ValueError, match="every"):
        mpc.MPCController(scenarios.get("straight").controller, every=0)


# ---------------------------------------------------------------- the batch engine
ROW_FIELDS = ("t", "pose", "person", "person_velocity", "estimate", "command", "errors", "V", "distance",
              "bearing", "saturation", "track")
#: (scenario, seed, perfect sensing): a walker that turns, one that circles, and the straight one without noise.
BATCH_CASES = (("sine-high", 3, False), ("circle", 1, False), ("straight", 0, True))


@pytest.mark.parametrize("name", CLOSED_FORM)
def test_the_batch_engine_runs_the_interceptor_as_the_readable_path(name):
    """Whole episodes of every closed-form interceptor on the batch engine (the
    interceptor's Function in the step) equal simulate(controller=...) to 1e-9:
    every row, the modes, the arrival, and the metrics of the summary."""
    from interception.simulation import metrics
    from interception.batch import batch
    from interception import build

    engine = "compiled" if build.compiler() else "vm"
    tasks = [batch.Task(scenarios.get(w).replace(seed=seed), None, perfect, name) for w, seed, perfect in BATCH_CASES]
    episodes = batch.run_batch(tasks, engine, rows=True)
    summaries = batch.run(tasks, engine)
    for task, got, summary in zip(tasks, episodes, summaries):
        want = _episode(name, task.scenario, task.perfect)
        assert len(got.t) == len(want.t), (name, task.scenario.name)
        for field in ROW_FIELDS:
            a, b = np.asarray(getattr(got, field), float), np.asarray(getattr(want, field), float)
            assert np.array_equal(np.isnan(a), np.isnan(b)), field
            assert np.nanmax(np.abs(a - b), initial=0.0) <= 1e-9, (name, task.scenario.name, field)
        assert (got.mode == want.mode).all() and got.arrival_index == want.arrival_index
        for key, value in want.metrics.items():
            if isinstance(value, float):
                assert summary[key] == pytest.approx(value, abs=1e-9, nan_ok=True), key
            else:
                assert summary[key] == value, key
        assert summary["failure"] == metrics.failure(want)
    assert len({s["arrival_time_s"] for s in summaries}) == len(summaries)  # the cases do differ


def test_the_mpc_is_refused_by_the_batch_engine_with_a_reason():
    from interception.batch import batch

    with pytest.raises(ValueError, match="mpc.*simulate"):
        batch.variant(batch._task(batch.Task(scenarios.get("straight"), None, False, "mpc")))


def test_an_interceptor_in_the_loop_is_fitted_to_the_camera():
    """Given a controller, simulate leaves its configuration alone; fitted_to_sensing gives
    what the default controller gets: the camera's view limit and detection interval."""
    from interception.simulation import camera
    s = scenarios.get("straight")
    sensing = s.sensing()
    fitted = simulation.fitted_to_sensing(s.controller, sensing)
    cam = s.estimation.camera
    assert fitted.unseen_after == min(s.controller.unseen_after, camera.detection_interval(cam))
    assert fitted.view_limit == min(s.controller.view_limit, camera.view_limit(cam, s.controller.omega_max))
    assert fitted.unseen_after < s.controller.unseen_after  # the 15 Hz camera: 1/15 s, below the default 0.1 s
    assert simulation.fitted_to_sensing(s.controller, simulation.PerfectSensing()) == s.controller
