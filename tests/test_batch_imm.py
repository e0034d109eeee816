"""The batch engine with the tracked IMM (the sensing models "imm" and "ct")
equals the readable path, :func:`simulation.simulate` with ``CameraEKF`` and
its :class:`~interception.estimation.imm.TrackedIMM` on filterpy's ``IMMEstimator``: every
row (states, estimates, commands, the track) and every metric to 1e-9.

One compiled chunk serves every test here (the rows of the default policy
with the IMM; "ct" is the same Function with ``turn_only``); other settings,
and the metrics of the final state, run in casadi's virtual machine, which
needs no build.
"""

import math

import numpy as np
import pytest
from test_batch import assert_same_episode, assert_same_metrics, reference

from interception.batch import batch, imm_step
from interception.batch.episode_step import IMM_STATE, PARAMETERS, STATE
from interception.comparison import experiments
from interception.people import pedestrians
from interception.simulation import scenarios


@pytest.fixture(scope="module")
def engine():
    from interception import build

    return "compiled" if build.compiler() else "vm"


def with_model(scenario, model, seed):
    return scenario.replace(estimation=scenario.estimation.replace(model=model), seed=seed)


def assert_equal_runs(tasks, engine):
    episodes = batch.run_batch(tasks, engine, rows=True)
    for (scenario, config, _), got in zip(tasks, episodes):
        want, _ = reference(scenario, config)
        assert want.sensing["model"] == scenario.estimation.model
        assert_same_episode(got, want)
        assert got.metrics == pytest.approx(want.metrics, abs=1e-9)
    return episodes


#: Table I's walkers, several seeds each, with the IMM and with the turning walker's EKF alone.
TABLE_I = [("straight", "imm", 0), ("straight", "imm", 1), ("sine-low", "imm", 2), ("sine-high", "imm", 3),
           ("sine-high", "imm", 4), ("circle", "imm", 5), ("circle", "imm", 6), ("circle", "ct", 7),
           ("sine-high", "ct", 8), ("sine-low", "ct", 9)]


@pytest.mark.parametrize("walker", scenarios.TABLE_I)
def test_table_i_walkers_with_the_imm_equal_the_readable_path(walker, engine):
    tasks = [(with_model(scenarios.get(w), m, seed), None, False) for w, m, seed in TABLE_I if w == walker]
    episodes = assert_equal_runs(tasks, engine)
    # the estimate is the IMM's: it differs from the constant-velocity EKF's (same seeds)
    cv = batch.run_batch([(s.replace(estimation=s.estimation.replace(model="cv")), c, p) for s, c, p in tasks],
                         engine, rows=True)
    assert any(len(a.t) != len(b.t) or np.abs(a.estimate - b.estimate).max() > 1e-3 for a, b in zip(episodes, cv))


@pytest.mark.parametrize("recording", pedestrians.RECORDINGS)
def test_recorded_people_with_the_imm_equal_the_readable_path(recording, engine):
    """People of each shipped recording (the first and the middle one of those with
    tracks of 12 s or more), as ``pedestrians`` runs them."""
    ids = pedestrians.people(recording, 12.0)
    people = [ids[0], ids[len(ids) // 2]]
    tasks = [(with_model(scenarios.recorded(recording, p, seed=p, min_duration=12.0), "imm", p), None, False)
             for p in people]
    tasks.append((with_model(scenarios.recorded(recording, ids[1], seed=ids[1], min_duration=12.0), "ct", ids[1]),
                  None, False))
    assert_equal_runs(tasks, engine)


def test_other_settings_and_the_metrics_of_the_final_state():
    """Cartesian detections, a noisy camera with occlusions, another period and
    policy, the turning walker's EKF alone: rows and the final state's metrics
    (what ``experiments.run_tasks`` reports), in the virtual machine."""
    circle, sine = scenarios.get("circle"), scenarios.get("sine-high")
    e = circle.estimation
    noisy = e.replace(model="imm", camera=e.camera.replace(sigma_bearing=0.03, p_miss=0.3, p_outlier=0.1,
                                                           occlusions=((2.0, 2.8),)))
    cartesian = e.replace(model="imm", filter=e.filter.replace(measurement="cartesian"))
    cases = [
        (circle.replace(seed=21, estimation=noisy), None),
        (sine.replace(seed=22, duration=12.0), sine.controller.replace(T=0.04, k1=0.8)),
        (with_model(circle, "ct", 23), circle.controller.replace(horizon_mode="fixed", goal="person")),
        (circle.replace(seed=24, estimation=cartesian, duration=10.0), None),
    ]
    cases[1] = (with_model(cases[1][0], "imm", 22), cases[1][1])
    tasks = [(s, c, False) for s, c in cases]
    assert_equal_runs(tasks, "vm")
    for (scenario, config, _), result in zip(tasks, batch.run(tasks, "vm")):
        want, failure = reference(scenario, config)
        assert_same_metrics(result, want.metrics, failure, want.sensing["tracked_fraction"])


def test_the_turning_walker_alone_is_the_graph_with_turn_only():
    """turn_only is the only parameter that differs between "ct" and "imm", and the
    IMM's parameters are IMMConfig's."""
    from interception.estimation.imm import IMMConfig

    s = scenarios.get("circle")
    tasks = [batch._task((with_model(s, m, 0), None, False)) for m in ("imm", "ct")]
    assert batch.variant(tasks[0]) == batch.variant(tasks[1])
    a, b = (batch.parameters(t) for t in tasks)
    differ = [name for name in PARAMETERS.names if not np.array_equal(a[PARAMETERS.slice(name)],
                                                                       b[PARAMETERS.slice(name)])]
    assert differ == ["turn_only"]
    c = IMMConfig()
    for name in imm_step.PARAMETERS[:-1]:
        assert a[PARAMETERS.slice(name)][0] == getattr(c, name)
    assert list(IMM_STATE.names[-3:]) == [name for name, _ in imm_step.FIELDS]
    assert IMM_STATE.names[:-3] == STATE.names  # the other steps carry none of it


def test_the_filter_step_mixes_as_filterpy():
    """The graph's predict and update of the two models against filterpy's
    ``IMMEstimator`` (``TurningIMM``), from a state where the models differ; then a
    detection so far from both that both likelihoods underflow: filterpy's floor
    keeps the mode probabilities at the predicted ones (0 / 0 without it)."""
    import casadi as ca

    from interception.estimation.ekf import FilterConfig
    from interception.estimation.imm import IMMConfig, TurningIMM

    config = IMMConfig(filter=FilterConfig(measurement="cartesian", sigma_position=0.05))
    ref = TurningIMM(config)
    ref.update([4.0, 1.0])
    for z in ([4.3, 1.05], [4.55, 1.2], [4.75, 1.4]):
        ref.predict(0.3, 0.1, 0.2)
        ref.update(z)
    p = {n: getattr(config, n) for n in imm_step.PARAMETERS[:-1]}
    p.update(T=0.2, turn_only=0.0, gate=config.filter.gate, clutter=math.inf)
    R = ca.DM(config.filter.sigma_position ** 2 * np.eye(2))

    def state():
        return {"imm_x": ca.vertcat(*(ca.DM(f.x) for f in ref.filters)),
                "imm_P": ca.vertcat(*(ca.reshape(ca.DM(f.P), 25, 1) for f in ref.filters)),
                "imm_mu": ca.DM(ref.mu)}

    def same(xs, Ps, mu, mu_want):
        for x, P, f in zip(xs, Ps, ref.filters):
            np.testing.assert_allclose(np.array(x), f.x, rtol=0, atol=1e-12)
            np.testing.assert_allclose(np.array(P), f.P, rtol=0, atol=1e-12)
        np.testing.assert_allclose(np.array(ca.vertcat(*mu)).ravel(), mu_want, rtol=0, atol=1e-14)

    assert not np.allclose(ref.filters[0].x, ref.filters[1].x)
    for z, accepted_want in (([4.9, 1.65], True), ([12.0, -6.0], False)):
        xs, Ps, mu = imm_step._predict(state(), (0.3, 0.1), p)
        ref.predict(0.3, 0.1, 0.2)
        same(xs, Ps, mu, ref.mu)
        predicted = ref.mu
        accepted, xs, Ps, mu = imm_step._update(xs, Ps, mu, ca.DM(z), R, p, p["clutter"], "cartesian")
        assert bool(accepted) == accepted_want
        ref._imm.update(np.array(z))  # filterpy's update, whatever the gate says
        same(xs, Ps, mu, ref._imm.mu)
    assert [f.likelihood for f in ref.filters] == [imm_step.LIKELIHOOD_FLOOR] * 2
    np.testing.assert_allclose(ref._imm.mu, predicted, rtol=0, atol=1e-15)  # cbar L / sum(cbar L), L equal


def test_run_tasks_sends_the_imm_to_the_batch_engine(monkeypatch):
    """``experiments.run_tasks`` (``table``, ``pedestrians``) runs the models "imm" and
    "ct" on the batch engine; a camera with latency still on the readable path."""
    calls = []
    monkeypatch.setattr(batch, "run", lambda tasks, **kw: calls.append(("batch", len(tasks))) or [None] * len(tasks))
    monkeypatch.setattr(experiments, "run_many", lambda tasks, *a, **kw: calls.append(("readable", len(tasks)))
                        or [None] * len(tasks))
    s = scenarios.get("circle")
    experiments.run_tasks([(with_model(s, m, 0), s.controller, False) for m in ("imm", "ct", "cv")], progress=False)
    late = s.replace(estimation=s.estimation.replace(model="imm", camera=s.estimation.camera.replace(latency=0.1)))
    experiments.run_tasks([(late, s.controller, False)], progress=False)
    assert calls == [("batch", 3), ("readable", 1)]


def test_compare_runs_the_imm_on_the_batch_engine():
    """``compare(model="imm")``: our interceptor's figures are those of the readable
    episodes with the IMM (``compare._python_episode``), not the constant-velocity EKF's."""
    from interception.comparison import compare
    from interception.cli import main

    rows = {m: compare.compare(["circle"], tracks=[], interceptor_names=["ours"], seeds=2, model=m)[0]
            for m in ("imm", "cv")}
    s = scenarios.get("circle")
    runs = [compare._python_episode(("ours", with_model(s, "imm", k), False, False)) for k in range(2)]
    arrivals = [r["arrival_time_s"] for r in runs if r["arrived"]]
    angles = [abs(r["approach_angle_error_deg"]) for r in runs if r["arrived"]]
    assert rows["imm"]["arrival_time_s"] == pytest.approx(np.mean(arrivals), abs=1e-9)
    assert rows["imm"]["approach_angle_error_deg"] == pytest.approx(np.mean(angles), abs=1e-9)
    assert rows["imm"]["success_rate"] == np.mean([r["intercepted"] for r in runs])
    # the approach angle, not the arrival time: arrivals fall on the 0.02 s control grid, and
    # two seeds' mean arrival can be the same with either filter (6.16 s at this version)
    assert rows["imm"]["approach_angle_error_deg"] != pytest.approx(rows["cv"]["approach_angle_error_deg"], abs=0.1)
    assert main(["compare", "--scenarios", "circle", "--prediction-model", "imm", "--perfect-sensing"]) == 2


def test_the_imm_of_three_models_equals_the_readable_path():
    """The sensing model "imm3" (the steady turn as the third model): the circle, the
    sine walker and a recorded person, every row and metric to 1e-9, in the virtual machine."""
    ids = pedestrians.people("ucy_zara01", 12.0)
    tasks = [(with_model(scenarios.get("circle"), "imm3", 5), None, False),
             (with_model(scenarios.get("sine-high"), "imm3", 3), None, False),
             (with_model(scenarios.recorded("ucy_zara01", ids[0], seed=ids[0], min_duration=12.0), "imm3", ids[0]),
              None, False)]
    episodes = assert_equal_runs(tasks, "vm")
    assert batch.variant(batch._task(tasks[0]))[6] == "camera-imm3"
    # three models: the steady turn's block is the last of the state's, and it is used
    two = batch.run_batch([(with_model(s, "imm", s.seed), c, p) for s, c, p in tasks[:1]], "vm", rows=True)
    assert np.abs(episodes[0].estimate - two[0].estimate[:len(episodes[0].t)]).max() > 1e-3
