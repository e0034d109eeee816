"""The filter's fast path (FastTargetEKF: the generated steps on casadi buffers)
equals the readable one (TargetEKF: filterpy) to 1e-12, over whole closed-loop
episodes with the camera's misses, outliers and track losses."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import examples

from interception.estimation import ekf_step
from interception.simulation import simulation
from interception.simulation import scenarios
from interception.estimation.ekf import FastTargetEKF, FilterConfig, TargetEKF
from interception.simulation.sensing import CameraEKF

TOLERANCE = 1e-12


def run_pair(scenario, config=None):
    """The scenario's closed loop with the filterpy filter and with the fast one."""
    out = []
    for fast in (False, True):
        sensing = CameraEKF(scenario.estimation, seed=scenario.seed, fast=fast)
        out.append((simulation.simulate(scenario, config, sensing=sensing), sensing))
    return out


@pytest.mark.parametrize("name, seed, measurement", [
    ("straight", 0, "range-bearing"), ("sine-high", 3, "range-bearing"), ("circle", 1, "cartesian"),
    ("stationary", 2, "cartesian")])
def test_fast_filter_equals_filterpy_over_closed_loop_episodes(name, seed, measurement):
    s = scenarios.get(name).replace(seed=seed)
    e = s.estimation
    s = s.replace(estimation=e.replace(filter=e.filter.replace(measurement=measurement)))
    (slow, slow_sensing), (fast, fast_sensing) = run_pair(s)
    assert isinstance(fast_sensing.ekf, FastTargetEKF) and not isinstance(slow_sensing.ekf, FastTargetEKF)
    assert len(slow.t) == len(fast.t)
    for field in ("estimate", "command", "pose", "track"):
        assert np.max(np.abs(getattr(slow, field) - getattr(fast, field))) <= TOLERANCE, field
    a, b = slow_sensing.history, fast_sensing.history
    assert np.max(np.abs(a["variance"] - b["variance"])) <= TOLERANCE
    assert list(a["event"]) == list(b["event"])
    statuses = [s for s, _, _ in slow_sensing._events]
    assert statuses == [s for s, _, _ in fast_sensing._events]
    nis = np.array([n for _, n, _ in slow_sensing._events]), np.array([n for _, n, _ in fast_sensing._events])
    assert np.allclose(*nis, rtol=TOLERANCE, atol=TOLERANCE, equal_nan=True)  # an outlier's NIS may be 1e3
    assert "accepted" in statuses
    assert slow.sensing.keys() == fast.sensing.keys()
    for key, value in slow.sensing.items():
        if isinstance(value, float):
            assert np.isclose(value, fast.sensing[key], rtol=TOLERANCE, atol=TOLERANCE, equal_nan=True), key
        else:
            assert value == fast.sensing[key], key


def test_compiled_loop_equals_the_readable_one_over_an_episode():
    """A robot loop at its fastest (the fast filter's steps and the policy compiled
    to C) against filterpy and the policy in casadi's virtual machine: the same
    closed loop to 1e-12, through misses, outliers, track losses and re-acquisitions."""
    from interception import InterceptionController, build

    if build.compiler() is None:
        pytest.skip("no C compiler here")
    s = scenarios.get("sine-high").replace(seed=4)
    s = s.replace(estimation=s.estimation.replace(camera=s.estimation.camera.replace(
        p_miss=0.3, p_outlier=0.3, occlusions=((2.0, 5.5),))))
    runs = []
    for fast, engine in ((False, "vm"), (True, "compiled")):
        sensing = CameraEKF(s.estimation, seed=s.seed, fast=fast, engine=engine)
        config = s.controller.replace(view_limit=min(s.controller.view_limit, sensing.view_limit(s.controller.omega_max)))
        controller = InterceptionController(config, engine=engine)
        runs.append((simulation.simulate(s, config, sensing=sensing, controller=controller), sensing))
    (slow, slow_sensing), (fast, fast_sensing) = runs
    assert isinstance(fast_sensing.ekf, FastTargetEKF)
    assert len(slow.t) == len(fast.t)
    for field in ("estimate", "command", "pose", "track"):
        assert np.max(np.abs(getattr(slow, field) - getattr(fast, field))) <= TOLERANCE, field
    # The errors (e, alpha, theta_e, sigma): e to 1e-12 m, and the angles as the lengths
    # e times angle, to 1e-12 m. An angle seen from e metres away changes by about
    # (change of the estimate) / e: at the arrival (e of a few mm) the compiled code's
    # rounding, 1e-14 m in the estimate, moves an angle by 1e-12 rad.
    e = slow.errors[:, :1]
    assert np.max(np.abs(slow.errors[:, 0] - fast.errors[:, 0])) <= TOLERANCE
    assert np.max(np.abs(e * (slow.errors[:, 1:] - fast.errors[:, 1:]))) <= TOLERANCE
    assert list(slow.mode) == list(fast.mode)
    events = list(slow_sensing.history["event"])
    assert list(fast_sensing.history["event"]) == events
    assert "rejected" in events and "reinitialised" in events and "reacquire" in list(slow.mode)


def test_fast_filter_with_gaps_rejections_and_reinitialisation():
    """Step by step, both filters through the same detections: an outlier burst that
    loses the track, a long gap, the re-initialisation; every status, NIS, x and P."""
    for measurement in ("range-bearing", "cartesian"):
        config = FilterConfig(measurement=measurement)
        slow, fast = TargetEKF(config), FastTargetEKF(config)
        rng = np.random.default_rng(4)
        R = np.array([[0.02, 0.004], [0.004, 0.03]])
        statuses = set()
        for k in range(400):
            v, omega = 0.6, 0.5 * np.sin(0.03 * k)
            for f in (slow, fast):
                f.predict(v, omega, 0.02)
            z = np.array([5.0 + 0.5 * np.sin(0.01 * k), 0.3]) + 0.02 * rng.standard_normal(2)
            if 100 <= k < 110:
                z = z + [3.0, 0.8]  # outliers: rejected, then the track is lost
            if k % 3 or 200 <= k < 380:  # detections every third step, and a long gap
                continue
            extra = (R,) if measurement == "cartesian" else ()
            a, b = slow.update(z, *extra), fast.update(z, *extra)
            statuses.add(a.status)
            assert a.status == b.status
            assert np.isclose(a.nis, b.nis, rtol=TOLERANCE, atol=TOLERANCE, equal_nan=True)
            assert np.max(np.abs(slow.x - fast.x)) <= TOLERANCE
            assert np.max(np.abs(slow.P - fast.P)) <= TOLERANCE
            assert slow.track() == pytest.approx(fast.track(), abs=TOLERANCE)
        assert {"initialised", "accepted", "rejected", "reinitialised"} <= statuses


def test_fast_filter_reset_snapshot_and_restore():
    """After a reset the buffers still read the filter's state; restore goes back exactly."""
    f = FastTargetEKF()
    f.update([5.0, 0.2])
    f.predict(0.5, 0.1, 0.02)
    first = f.x
    f.reset()
    assert f.estimate() is None
    f.update([5.0, 0.2])
    f.predict(0.5, 0.1, 0.02)
    assert np.array_equal(f.x, first)
    saved = f.snapshot()
    f.update([5.02, 0.21])
    moved = f.x
    f.restore(saved)
    assert np.array_equal(f.x, first)
    f.update([5.02, 0.21])
    assert np.array_equal(f.x, moved)
    f.set_state([0.1, 0.2, 3.0, 1.0], np.eye(4))
    slow = TargetEKF()
    slow.set_state([0.1, 0.2, 3.0, 1.0], np.eye(4))
    for g in (f, slow):
        g.predict(0.3, -0.2, 0.05)
    assert np.max(np.abs(f.P - slow.P)) <= TOLERANCE


@pytest.mark.parametrize("call, match", [
    (lambda f: f.update([np.nan, 0.1]), "z must be finite"),
    (lambda f: f.update([1.0, 2.0, 3.0]), "z must have shape"),
    (lambda f: f.update([-1.0, 0.1]), "depth z"),
    (lambda f: f.predict(0.1, 0.0, 0.0), "T must be"),
    (lambda f: f.predict(float("inf"), 0.0, 0.02), "v must be"),
])
def test_fast_filter_refuses_what_the_reference_refuses(call, match):
    for cls in (TargetEKF, FastTargetEKF):
        f = cls()
        f.update([5.0, 0.2])
        with pytest.raises(ValueError, match=match):
            call(f)


@settings(max_examples=200, deadline=None)
@given(st.lists(st.floats(-2, 2), min_size=16, max_size=16), st.floats(-1.0, 1.0))
def test_the_positive_definiteness_flag_is_sylvesters(entries, shift):
    """update_function's ``definite`` flag (leading principal minors > 0) against the
    eigenvalues of the same symmetric matrix."""
    import casadi as ca

    A = np.reshape(entries, (4, 4))
    M = (A + A.T) / 2 + shift * np.eye(4)
    eigenvalues = np.linalg.eigvalsh(M)
    if np.min(np.abs(eigenvalues)) < 1e-6:  # too near the boundary for either test to be exact
        return
    S = ca.SX.sym("M", 4, 4)
    flag = ca.Function("flag", [S], [ekf_step._leading_minors_positive(S)])
    assert bool(flag(M)) == bool(eigenvalues[0] > 0)


def test_a_loop_step_is_one_generated_call(monkeypatch):
    """A robot loop's step on a live track (predict, update, estimate, track) evaluates
    one generated function: the predict is held and fused with the update, whose
    call also gives the track's bearings and sigma_pos; a missed detection's step
    is the predict's call alone."""
    from interception.estimation import ekf as ekf_module

    calls = []
    evaluate = ekf_module._Call.__call__
    monkeypatch.setattr(ekf_module._Call, "__call__", lambda self: (calls.append(self), evaluate(self))[1])
    f = FastTargetEKF()
    f.update([6.0, 0.4])
    for k in range(6):
        f.predict(0.5, 0.2, 0.02)
        f.update([6.0 - 0.01 * k, 0.4])
        f.estimate(), f.track()
    calls.clear()
    f.predict(0.5, 0.2, 0.02)
    assert f.update([5.93, 0.4]).status == "accepted"
    f.estimate(), f.track()
    assert len(calls) == 1
    calls.clear()
    f.predict(0.5, 0.2, 0.02)
    f.update(None)
    f.estimate(), f.track()
    assert len(calls) == 1


operations = st.lists(st.one_of(
    st.tuples(st.just("predict"), st.floats(-1.0, 1.0), st.floats(-1.5, 1.5), st.sampled_from([0.02, 0.05])),
    st.tuples(st.just("update"), st.floats(3.0, 8.0), st.floats(-0.5, 0.5)),
    st.tuples(st.just("miss")), st.tuples(st.just("read")), st.tuples(st.just("snapshot")),
    st.tuples(st.just("restore")), st.tuples(st.just("confirm")), st.tuples(st.just("set_state"))),
    min_size=1, max_size=60)


@settings(max_examples=examples(60), deadline=None)
@given(operations, st.sampled_from(["range-bearing", "cartesian"]))
def test_the_held_predict_is_the_readable_filter_in_any_order_of_use(ops, measurement):
    """The fast filter holds a predict until it is next used: in any order of
    predicts, updates, misses, reads (x, P, estimate, track, bearings), snapshots
    and restores, confirmations and set states, it is TargetEKF to 1e-12."""
    config = FilterConfig(measurement=measurement)
    slow, fast = TargetEKF(config), FastTargetEKF(config)
    saved = {}

    def same():
        assert slow.initialised == fast.initialised and slow.has_track == fast.has_track
        assert (slow.estimate() is None) == (fast.estimate() is None)
        if slow.initialised:
            assert np.max(np.abs(slow.x - fast.x)) <= TOLERANCE
            assert np.max(np.abs(slow.P - fast.P)) <= TOLERANCE
            assert np.allclose(slow.estimate(), fast.estimate(), rtol=0, atol=TOLERANCE)
        assert slow.track() == pytest.approx(fast.track(), abs=TOLERANCE)
        for name in ("bearing", "confirmed_bearing", "reacquire_bearing", "sigma_pos", "line_of_sight_deviation"):
            if slow.initialised or name != "bearing":
                assert getattr(slow, name) == pytest.approx(getattr(fast, name), abs=TOLERANCE), name
        held = slow.confirmed_position, fast.confirmed_position
        assert (held[0] is None) == (held[1] is None)
        if held[0] is not None:
            assert np.allclose(*held, rtol=0, atol=TOLERANCE)

    fast.update([5.0, 0.2] if measurement == "range-bearing" else [5.0, 1.0])
    slow.update([5.0, 0.2] if measurement == "range-bearing" else [5.0, 1.0])
    for op in ops:
        name = op[0]
        if name == "predict":
            for f in (slow, fast):
                f.predict(*op[1:])
        elif name == "update":
            depth, bearing = op[1:]
            z = [depth, bearing] if measurement == "range-bearing" else [depth * np.cos(bearing),
                                                                          depth * np.sin(bearing)]
            a, b = slow.update(z), fast.update(z)
            assert a.status == b.status
            assert np.isclose(a.nis, b.nis, rtol=TOLERANCE, atol=TOLERANCE, equal_nan=True)
        elif name == "miss":
            assert slow.update(None).status == fast.update(None).status == "missed"
        elif name == "read":
            same()
        elif name == "snapshot":
            saved = {"slow": slow.snapshot(), "fast": fast.snapshot()}
        elif name == "restore" and saved:
            slow.restore(saved["slow"])
            fast.restore(saved["fast"])
        elif name == "confirm" and slow.has_track:
            slow.confirm()
            fast.confirm()
        elif name == "set_state":
            for f in (slow, fast):
                f.set_state([0.3, -0.8, 4.0, 1.0], np.diag([0.5, 0.5, 0.04, 0.06]))
    same()
