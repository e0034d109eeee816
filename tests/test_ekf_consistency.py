"""The filter at work: consistency (NEES, NIS), gating, missed detections, bad
input, positive definiteness, and the generated casadi step against filterpy.

Monte-Carlo runs are seeded: every number here is the same on every run. The
truth is simulated in the world frame (the exact unicycle step of the robot,
a person whose world acceleration is white with the filter's intensity q,
sampled exactly per step) and seen through the generated eq. (3), so the
filter's relative-frame model is checked against an independent computation.
The truth of all runs is computed at once (arrays through ``evaluate``); the
filter runs per run.
"""

import functools
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from conftest import examples
from scipy.stats import chi2, t as student

from interception.estimation import ekf_step
from interception import generated as G
from interception.estimation.ekf import FilterConfig, TargetEKF
from interception.evaluate import evaluate

RUNS = 60
T = 1 / 15  #: detections at 15 Hz, one filter step per detection
STEPS = 300  #: 20 s
SIGMA = 0.1  #: Cartesian measurement noise, m
Q = 0.05  #: white-acceleration intensity, m^2/s^3
SIGMA_V0 = 1.0


def band(dof, runs=RUNS, p=0.95):
    """The two-sided chi-square bounds of an average of ``runs`` independent
    dof-dimensional NEES/NIS values: the average over the runs at one step, or
    the average of independent innovations (a consistent filter's are white)."""
    return tuple(chi2.ppf([(1 - p) / 2, (1 + p) / 2], dof * runs) / runs)


def mean_interval(values, p=0.95):
    """The two-sided confidence interval of the overall mean of ``values`` [runs,
    steps]: the steps of one run are correlated (the NEES of neighbouring steps
    shares the error), the runs are independent, so the interval comes from the
    spread of the per-run means (Student t with runs - 1 degrees of freedom)."""
    per_run = np.asarray(values).mean(axis=1)
    half = student.ppf((1 + p) / 2, per_run.size - 1) * per_run.std(ddof=1) / math.sqrt(per_run.size)
    return per_run.mean() - half, per_run.mean() + half


def commands(k):
    """The robot drives at 0.5 m/s and turns at about 0.8 rad/s."""
    return 0.5, 0.8 + 0.2 * math.sin(0.5 * k * T)


@functools.cache
def truth(q_truth, seed=7, runs=RUNS, steps=STEPS):
    """(relative states [runs, steps, 4] in the order [vtx, vty, xi1, xi2], robot commands)."""
    rng = np.random.default_rng(seed)
    pose = np.zeros(3)
    p = np.tile([5.0, 1.0], (runs, 1))
    u = rng.normal(0.0, SIGMA_V0, (runs, 2))  # drawn from the filter's initial velocity prior
    C = q_truth * np.array([[T ** 3 / 3, T ** 2 / 2], [T ** 2 / 2, T]])
    L = np.linalg.cholesky(C) if q_truth > 0 else np.zeros((2, 2))
    out = np.empty((runs, steps, 4))
    for k in range(steps):
        if k > 0:
            pose = np.array([float(o) for o in G.unicycle_step(*pose, *commands(k - 1), T)])
            noise = rng.standard_normal((runs, 2, 2)) @ L.T  # [run, axis, (position, velocity)]
            p += u * T + noise[:, :, 0]
            u += noise[:, :, 1]
        xi1, xi2, vtx, vty = evaluate("relative_state", *pose, p[:, 0], p[:, 1], u[:, 0], u[:, 1])
        out[:, k] = np.column_stack([vtx, vty, xi1, xi2])
    return out


def run(process, q_truth, measurement="cartesian", gate_probability=0.99, outliers=0.0, gap=None, seed=11):
    """Filter every run; returns NEES [runs, steps], NIS of gated detections, and counts."""
    states = truth(q_truth)
    rng = np.random.default_rng(seed)
    config = FilterConfig(process=process, measurement=measurement, q=Q, sigma_position=SIGMA,
                          sigma_velocity0=SIGMA_V0, gate_probability=gate_probability)
    nees = np.empty(states.shape[:2])
    nees_position = np.empty(states.shape[:2])
    sigma_pos = np.empty(states.shape[:2] + (2,))
    nis = []
    statuses = np.full(states.shape[:2], "", dtype=object)  # "" where there was no detection
    injected = np.zeros(states.shape[:2], bool)
    noise = rng.standard_normal(states.shape[:2] + (2,))
    is_outlier = rng.random(states.shape[:2]) < outliers
    direction = rng.uniform(-math.pi, math.pi, states.shape[:2])
    for r in range(states.shape[0]):
        ekf = TargetEKF(config)
        for k in range(states.shape[1]):
            if k > 0:
                ekf.predict(*commands(k - 1), T)
            s = states[r, k]
            missed = gap is not None and gap[0] <= k * T < gap[1]
            # A camera does not see a person nearer than its minimum range.
            missed |= measurement == "range-bearing" and math.hypot(*s[2:]) < 0.5
            if not missed:
                if measurement == "cartesian":
                    z = s[2:] + SIGMA * noise[r, k]
                    offset = 10 * SIGMA * np.array([math.cos(direction[r, k]), math.sin(direction[r, k])])
                else:
                    d, b = (float(o) for o in G.measure_range_bearing(*s))
                    var_d, var_b = (float(o) for o in G.range_bearing_variance(d, *config.noise))
                    z = np.array([d, b]) + np.sqrt([var_d, var_b]) * noise[r, k]
                    offset = 10 * np.sqrt([var_d, var_b]) * np.array([math.cos(direction[r, k]),
                                                                      math.sin(direction[r, k])])
                outlier = k > 1 and is_outlier[r, k]
                if outlier:
                    z = z + offset
                    z[0] = z[0] if measurement == "cartesian" else max(z[0], 0.05)  # a depth is positive
                result = ekf.update(z)
                statuses[r, k], injected[r, k] = result.status, outlier
                if result.status in ("accepted", "rejected"):
                    nis.append((result.nis, outlier))
            e, P = ekf.x - s, ekf.P
            nees[r, k] = e @ np.linalg.solve(P, e)
            nees_position[r, k] = e[2:] @ np.linalg.solve(P[2:, 2:], e[2:])
            sigma_pos[r, k] = np.sqrt(np.diag(P)[2:])
    return {"nees": nees, "nees_position": nees_position, "nis": np.array(nis), "statuses": statuses,
            "injected": injected, "sigma_pos": sigma_pos}


@functools.cache
def consistency(process, q_truth):
    return run(process, q_truth)


# ---------------------------------------------------------------- consistency
def test_derived_model_is_consistent_while_the_robot_turns():
    """Truth with the filter's own white acceleration. Each quantity against its own
    95 % interval: the NEES averaged over the 60 runs at each step inside the
    chi-square band of 60 runs (4 dof) at most steps; the overall NEES mean's
    confidence interval (from the independent runs) contains 4; the mean of all
    NIS values (independent innovations, 2 dof) inside the chi-square band of
    their number (about [1.96, 2.04] for 18,000 values)."""
    out = consistency("derived", Q)
    nees, nis = out["nees"], out["nis"][:, 0]
    low, high = band(4)
    per_step = nees.mean(axis=0)
    assert np.mean((per_step > low) & (per_step < high)) >= 0.9
    low, high = mean_interval(nees)
    assert low < 4 < high, (low, high)
    assert high - low < 0.5  # the interval is narrow enough to mean something
    low, high = band(2, runs=nis.size)
    assert low < nis.mean() < high, (nis.mean(), low, high)


def test_paper_model_is_inconsistent_while_the_robot_turns():
    """Same truth, same noise: the paper's (7) holds v^R constant while the robot turns,
    and its NEES lies far above the band (erratum model-rotation)."""
    derived, paper = consistency("derived", Q), consistency("paper", Q)
    high = band(4)[1]
    assert paper["nees"].mean() > 2 * high
    assert paper["nees"].mean() > 4 * derived["nees"].mean()
    assert paper["nis"][:, 0].mean() > band(2)[1]


def test_constant_velocity_truth_makes_the_derived_filter_conservative():
    """A walker of exactly constant velocity with q > 0 in the filter: NEES below the band
    (conservatism, not consistency); the paper's model is still above it."""
    derived, paper = consistency("derived", 0.0), consistency("paper", 0.0)
    assert mean_interval(derived["nees"][:, 15:])[1] < 4
    assert mean_interval(paper["nees"])[0] > 4


# ---------------------------------------------------------------- gating
def test_gate_accepts_clean_data():
    """At the 99 % gate, clean detections are rejected about 1 % of the time (<= 10 %)."""
    out = consistency("derived", Q)
    detected = out["statuses"] != ""
    rejected = np.mean(out["statuses"][detected] == "rejected")
    assert rejected <= 0.10
    assert 0.005 <= rejected <= 0.02  # the gate works at its level: binomial(18000, 0.01) is 1 +- 0.07 %


@pytest.mark.parametrize("measurement", ["cartesian", "range-bearing"])
def test_gate_rejects_ten_sigma_outliers(measurement):
    out = run("derived", Q, measurement=measurement, outliers=0.1)
    statuses, injected = out["statuses"], out["injected"]
    clean = ~injected & (statuses != "")
    assert injected.sum() > 1000
    assert np.mean(statuses[injected] == "rejected") >= 0.95
    assert np.mean(statuses[clean] == "rejected") <= 0.10
    # The rejected outliers leave the filter consistent.
    assert out["nees"].mean() < band(4)[1]


# ---------------------------------------------------------------- missed detections
@pytest.mark.parametrize("measurement", ["cartesian", "range-bearing"])
def test_filter_recovers_from_two_seconds_without_detections(measurement):
    """No detections from 8 s to 10 s: within 1 s after they resume, the position error is
    within 3 sigma in (almost) every run, and sigma is back to its level before the gap."""
    gap = (8.0, 10.0)
    out = run("derived", Q, measurement=measurement, gap=gap)
    k_before, k_end, k_after = int(gap[0] / T) - 1, int(gap[1] / T) - 1, int((gap[1] + 1.0) / T)
    sigma = out["sigma_pos"].mean(axis=0)  # [step, axis], over the runs
    # The gap did widen the covariance: the test is about a real loss.
    assert np.all(sigma[k_end] > 3 * sigma[k_before])
    # From 1 s after the detections resume: position error within 3 sigma (2-dof
    # Mahalanobis distance below the 99.73 % quantile) in 97 % of runs or more, at
    # each of 15 steps, and sigma back near its level before the gap.
    within = out["nees_position"][:, k_after:k_after + 15] <= chi2.ppf(0.9973, 2)
    assert within.mean(axis=0).min() >= 0.97
    assert np.all(sigma[k_after] < 1.5 * sigma[k_before])


# ---------------------------------------------------------------- bad input
def tracked_filter(measurement="range-bearing"):
    ekf = TargetEKF(FilterConfig(measurement=measurement))
    ekf.set_state([0.2, -1.0, 5.0, 1.0], np.diag([0.3, 0.3, 0.05, 0.05]))
    return ekf


def unchanged(ekf, before):
    x, P, *rest = ekf.snapshot()
    return np.array_equal(x, before[0]) and np.array_equal(P, before[1]) and rest == list(before[2:])


bad_numbers = st.sampled_from([math.nan, math.inf, -math.inf])


@settings(max_examples=examples(60))
@given(bad_numbers, st.integers(0, 1), st.sampled_from(["range-bearing", "cartesian"]))
def test_non_finite_measurement_is_refused(bad, index, measurement):
    ekf = tracked_filter(measurement)
    before = ekf.snapshot()
    z = [5.0, 0.2]
    z[index] = bad
    with pytest.raises(ValueError, match="z must be finite"):
        ekf.update(z)
    assert unchanged(ekf, before)


@settings(max_examples=examples(60))
@given(st.floats(-1.0, 0.0, allow_nan=False), st.integers(0, 1))
def test_negative_variance_is_refused(variance, index):
    ekf = tracked_filter("cartesian")
    before = ekf.snapshot()
    R = np.diag([0.01, 0.01])
    R[index, index] = variance
    with pytest.raises(ValueError, match="R must be positive definite"):
        ekf.update([5.0, 1.0], R)
    assert unchanged(ekf, before)


@settings(max_examples=examples(60))
@given(st.lists(st.floats(-3, 3, allow_nan=False), min_size=16, max_size=16), st.floats(-2.0, 0.0))
def test_non_positive_definite_covariance_is_refused(entries, shift):
    A = np.array(entries).reshape(4, 4)
    S = (A + A.T) / 2
    P = S - (np.linalg.eigvalsh(S).min() - shift) * np.eye(4)  # smallest eigenvalue = shift <= 0
    ekf = tracked_filter()
    before = ekf.snapshot()
    with pytest.raises(ValueError, match="P must be positive definite"):
        ekf.set_state([0, 0, 5, 1], P)
    assert unchanged(ekf, before)
    with pytest.raises(ValueError, match="P must be symmetric"):
        ekf.set_state([0, 0, 5, 1], np.diag([1.0, 1, 1, 1]) + np.triu(np.ones((4, 4)), 1))
    assert unchanged(ekf, before)


@pytest.mark.parametrize("call, name", [
    (lambda e: e.update([5.0, 0.2, 0.0]), "z must have shape"),
    (lambda e: e.update([[5.0, 0.2]]), "z must have shape"),
    (lambda e: e.update("near"), "z must be an array"),
    (lambda e: e.update([0.0, 0.2]), "z: the depth"),
    (lambda e: e.update([-1.0, 0.2]), "z: the depth"),
    (lambda e: e.update([5.0, 0.2], np.eye(2)), "R must be None"),
    (lambda e: e.set_state([0, 0, 5], np.eye(4)), "x must have shape"),
    (lambda e: e.set_state([0, 0, 5, 1], np.eye(3)), "P must have shape"),
    (lambda e: e.predict(0.5, 0.1, 0.0), "T must be"),
    (lambda e: e.predict(0.5, math.nan, 0.02), "omega must be"),
    (lambda e: e.predict(math.inf, 0.1, 0.02), "v must be"),
])
def test_bad_input_names_the_argument(call, name):
    ekf = tracked_filter()
    before = ekf.snapshot()
    with pytest.raises(ValueError, match=name):
        call(ekf)
    assert unchanged(ekf, before)


def test_wrong_shape_of_R_is_refused():
    ekf = tracked_filter("cartesian")
    before = ekf.snapshot()
    with pytest.raises(ValueError, match="R must have shape"):
        ekf.update([5.0, 1.0], np.eye(3))
    assert unchanged(ekf, before)


# ---------------------------------------------------------------- positive definite
operations = st.lists(st.tuples(
    st.floats(-1.0, 1.0), st.floats(-1.5, 1.5), st.floats(1e-3, 2.0),  # v, omega, T
    st.one_of(st.none(), st.tuples(st.floats(0.3, 20.0), st.floats(-math.pi, math.pi))),  # detection
), min_size=1, max_size=40)


@settings(max_examples=examples(80))
@given(operations, st.sampled_from(["range-bearing", "cartesian"]), st.sampled_from(["derived", "paper"]))
def test_covariance_stays_symmetric_positive_definite(ops, measurement, process):
    ekf = TargetEKF(FilterConfig(process=process, measurement=measurement, q=0.1))
    for v, omega, T_, detection in ops:
        ekf.predict(v, omega, T_)
        if detection is not None:
            d, b = detection
            ekf.update([d, b] if measurement == "range-bearing" else [d * math.cos(b), d * math.sin(b)])
        if ekf.initialised:
            P = ekf.P
            assert np.array_equal(P, P.T)
            assert np.linalg.eigvalsh(P).min() > 0


# ---------------------------------------------------------------- casadi step == filterpy
@st.composite
def filter_inputs(draw):
    x = np.array([draw(st.floats(-2, 2)), draw(st.floats(-2, 2)),
                  draw(st.floats(-15, 15)), draw(st.floats(-15, 15))])
    if math.hypot(x[2], x[3]) < 0.5:
        x[2] += 1.0
    L = np.tril(np.array(draw(st.lists(st.floats(-1, 1), min_size=16, max_size=16))).reshape(4, 4))
    P = L @ L.T + draw(st.floats(1e-3, 1.0)) * np.eye(4)
    commands = (draw(st.floats(-1, 1)), draw(st.floats(-1.5, 1.5)), draw(st.floats(1e-3, 0.5)))
    q = draw(st.floats(0.0, 1.0))
    detected = draw(st.booleans())
    gate_probability = draw(st.sampled_from([0.5, 0.99, 1 - 1e-9]))
    offset = np.array([draw(st.floats(-3, 3)), draw(st.floats(-3, 3))]) * draw(st.sampled_from([0.01, 0.3, 3.0]))
    A = np.array(draw(st.lists(st.floats(-0.3, 0.3), min_size=4, max_size=4))).reshape(2, 2)
    R = A @ A.T + draw(st.floats(1e-4, 0.1)) * np.eye(2)
    return x, P, commands, q, detected, gate_probability, offset, R


@settings(max_examples=examples(200))
@given(filter_inputs(), st.sampled_from(["derived", "paper"]), st.sampled_from(["range-bearing", "cartesian"]))
def test_casadi_step_equals_filterpy(inputs, process, measurement):
    x, P, (v, omega, T_), q, detected, gate_probability, offset, R = inputs
    config = FilterConfig(process=process, measurement=measurement, q=q if q > 0 else 0.0,
                          gate_probability=gate_probability)
    ekf = TargetEKF(config)
    ekf.set_state(x, P)
    ekf.predict(v, omega, T_)
    prior = ekf.x
    if measurement == "range-bearing":
        h = np.array([float(o) for o in G.measure_range_bearing(*prior)])
        z = np.array([max(h[0] + offset[0], 0.1), h[1] + offset[1]])
        noise = np.array(config.noise)
    else:
        z = prior[2:] + offset
        noise = R
    result = ekf.update(z, R if measurement == "cartesian" else None) if detected else ekf.update(None)

    step = ekf_step.step_function(process, measurement)
    x_next, P_next, nis, accepted = step(x, P, z, noise, float(detected), v, omega, T_, config.q, config.gate,
                                         config.clutter)
    assert bool(accepted) == (result.status == "accepted")
    assert np.allclose(np.array(x_next)[:, 0], ekf.x, rtol=1e-10, atol=1e-10)
    assert np.allclose(np.array(P_next), ekf.P, rtol=1e-10, atol=1e-10)
    if detected:
        assert math.isclose(float(nis), result.nis, rel_tol=1e-10, abs_tol=1e-10)


@pytest.mark.parametrize("measurement", ["range-bearing", "cartesian"])
def test_casadi_episode_equals_filterpy(measurement):
    """A whole episode in one call (mapaccum of the step, x and P carried) equals the
    filter run step by step: detections, misses and an outlier included."""
    states = truth(Q)[0, :60]
    rng = np.random.default_rng(3)
    config = FilterConfig(measurement=measurement, q=Q)
    ekf = TargetEKF(config)
    x0, P0 = states[0] + [0.3, -0.2, 0.1, 0.05], np.diag([1.0, 1.0, 0.05, 0.05])
    ekf.set_state(x0, P0)
    R = np.diag([0.01, 0.02])
    zs, detected, xs = [], [], []
    for k in range(1, len(states)):
        ekf.predict(*commands(k - 1), T)
        h = np.array([float(o) for o in G.measure_range_bearing(*states[k])]) if measurement == "range-bearing" \
            else states[k, 2:]
        z = h + 0.02 * rng.standard_normal(2) + (3.0 if k == 30 else 0.0)
        seen = k % 7 != 0
        ekf.update(z, R if measurement == "cartesian" else None) if seen else ekf.update(None)
        zs.append(z), detected.append(float(seen)), xs.append(ekf.x)
    n = len(zs)
    episode = ekf_step.step_function("derived", measurement).mapaccum("episode", n, 2)
    noise = np.tile(R, (1, n)) if measurement == "cartesian" else np.tile(np.reshape(config.noise, (3, 1)), (1, n))
    v, omega = np.array([commands(k - 1) for k in range(1, len(states))]).T
    x_all, P_all, nis, accepted = episode(x0, P0, np.array(zs).T, noise, np.array(detected)[None, :],
                                          v[None, :], omega[None, :], T, Q, config.gate, config.clutter)
    assert np.allclose(np.array(x_all).T, np.array(xs), rtol=1e-10, atol=1e-10)
    assert np.allclose(np.array(P_all)[:, -4:], ekf.P, rtol=1e-10, atol=1e-12)
    assert 0 < np.sum(np.array(accepted)) < n  # some steps missed or rejected
