"""`interception sweep`: parameter grids and samples on the batch engine,
locally and on a Dask cluster; the rows are the episodes' own metrics."""

import csv
import json
import math

import numpy as np
import pytest

from interception.simulation import simulation
from interception.simulation import scenarios
from interception.batch import batch
from interception.comparison import sweep
from interception.cli import main


def test_parse_grids_lists_and_intervals():
    specs = sweep.parse(["k1=0.5:3:6", "beta=0,0.3", "horizon=10:60:3"])
    assert list(specs) == ["k1", "beta", "horizon"]
    assert specs["k1"].grid() == pytest.approx([0.5, 1.0, 1.5, 2.0, 2.5, 3.0])
    assert specs["beta"].grid() == [0.0, 0.3]
    assert specs["horizon"].grid() == [10, 35, 60]
    assert len(sweep.combinations(specs)) == 6 * 2 * 3


@pytest.mark.parametrize("spec, message", [
    ("k1", "must be NAME=VALUES"),
    ("gain=1", "must be one of k1, k2"),
    ("k1=a,2", "must be finite numbers"),
    ("k1=3:1:4", "LOW must not exceed HIGH"),
    ("k1=1:2:0", "COUNT must be a whole number >= 1"),
    ("horizon=2.5", "whole numbers >= 0"),
])
def test_parse_refuses_bad_values(spec, message):
    with pytest.raises(ValueError, match=message):
        sweep.parse([spec])


def test_random_sample_is_seeded_and_within_the_intervals():
    specs = sweep.parse(["k1=0.5:3", "horizon=10:60", "beta=0,0.2,0.4"])
    a = sweep.combinations(specs, random=200, sample_seed=4)
    assert a == sweep.combinations(specs, random=200, sample_seed=4)
    assert a != sweep.combinations(specs, random=200, sample_seed=5)
    k1 = np.array([c["k1"] for c in a])
    assert k1.min() >= 0.5 and k1.max() <= 3.0 and k1.std() > 0.5
    assert all(isinstance(c["horizon"], int) and 10 <= c["horizon"] <= 60 for c in a)
    assert {c["beta"] for c in a} == {0.0, 0.2, 0.4}
    with pytest.raises(ValueError, match="needs a count for a grid"):
        sweep.combinations(sweep.parse(["k1=0.5:3"]))


def test_apply_sets_each_part():
    s, c = sweep.apply(scenarios.get("straight"), {"k1": 2.0, "horizon": 30, "speed": 1.4, "sigma_bearing": 0.02,
                                                   "q": 0.5, "predict": 0})
    assert (c.k1, c.horizon, c.horizon_mode, c.predict) == (2.0, 30, "fixed", False)
    assert s.controller == c and s.walker.speed == 1.4
    assert s.estimation.camera.sigma_bearing == 0.02 and s.estimation.filter.q == 0.5
    with pytest.raises(ValueError, match="p_miss must be a finite number >= 0 and <= 1"):
        sweep.apply(scenarios.get("straight"), {"p_miss": 1.5})


def test_rows_are_the_episodes_of_the_python_path():
    specs = sweep.parse(["k2=3,8", "speed=1.0,1.4"])
    rows, info = sweep.run(["sine-low"], specs, seeds=2, engine="auto", progress=False)
    assert info["episodes"] == len(rows) == 8 and info["combinations"] == 4
    for row in rows[::3]:
        scenario, config = sweep.apply(scenarios.get("sine-low"), {"k2": row["k2"], "speed": row["speed"]})
        episode = simulation.simulate(scenario.replace(seed=row["seed"]), config,
                                      sensing=scenario.replace(seed=row["seed"]).sensing())
        for key in ("arrival_time_s", "min_distance_m", "path_length_m", "heading_error_deg"):
            assert math.isclose(row[key], episode.metrics[key], abs_tol=1e-9), key
        assert row["intercepted"] == episode.metrics["intercepted"]
    assert len({(r["k2"], r["arrival_time_s"]) for r in rows}) > 4  # the parameters made a difference


def test_cli_writes_csv_and_a_summary(tmp_path, capsys):
    out = tmp_path / "rows.csv"
    code = main(["sweep", "--target", "straight", "--target", "stationary", "--param", "k1=1,2", "--seeds", "3",
                 "--output", str(out), "--processes", "1"])
    assert code == 0
    captured = capsys.readouterr()
    assert "sweep: 12 episodes (2 combinations x 3 seeds x 2 scenarios" in captured.out
    assert "success rate" in captured.out and "12/12" not in captured.err  # the bar: on a terminal only
    with open(out) as f:
        table = list(csv.DictReader(f))
    assert len(table) == 12
    assert list(table[0])[:3] == ["target", "seed", "k1"] and "approach_angle_error_deg" in table[0]
    assert {r["target"] for r in table} == {"straight", "stationary"}


def test_cli_json(tmp_path, capsys):
    assert main(["sweep", "--param", "beta=0,0.3", "--seeds", "2", "--json", "--output",
                 str(tmp_path / "r.csv"), "--processes", "1"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["episodes"] == 4 and len(report["combinations"]) == 2
    assert 0 <= report["overall"]["success_rate"] <= 1


@pytest.mark.parametrize("options, message", [
    (["--param", "k1=-1"], "k1 must be a finite number > 0"),
    (["--param", "gain=1"], "the parameter must be one of"),
    (["--seeds", "0"], "--seeds: must be a whole number >= 1"),
    (["--output", "/nonexistent-folder/x.csv"], "does not exist"),
])
def test_cli_bad_values_exit_2_with_one_line(options, message, capsys):
    try:
        code = main(["sweep", *options])
    except SystemExit as exc:  # refused by the argument parser
        code = exc.code
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0], err


def test_dask_cluster_runs_the_same_batches(monkeypatch):
    distributed = pytest.importorskip("dask.distributed", reason="dask.distributed is not installed "
                                                                 "(pip install 'interception[dask]')")
    monkeypatch.setattr(batch, "BATCH", 4)
    tasks = [(scenarios.get("straight").replace(seed=s, duration=12.0), None, False) for s in range(10)]
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        remote = batch.run(tasks, scheduler=cluster.scheduler_address)
    assert remote == batch.run(tasks)


def test_unreachable_scheduler_is_a_clear_error(monkeypatch):
    pytest.importorskip("dask.distributed", reason="dask.distributed is not installed")
    monkeypatch.setattr(batch, "DASK_TIMEOUT", "1s")
    with pytest.raises(ValueError, match="scheduler: cannot connect to"):
        batch._dask_client("tcp://127.0.0.1:9")


def test_the_prediction_model_is_the_sensings():
    """With model="imm" the rows are the readable loop's episodes with the IMM, and not the EKF's."""
    rows, info = sweep.run(["circle"], {}, seeds=2, engine="auto", progress=False, model="imm")
    assert info["prediction_model"] == "imm"
    cv, _ = sweep.run(["circle"], {}, seeds=2, engine="auto", progress=False)
    for row, straight in zip(rows, cv):
        scenario = scenarios.get("circle").replace(seed=row["seed"])
        scenario = scenario.replace(estimation=scenario.estimation.replace(model="imm"))
        episode = simulation.simulate(scenario, scenario.controller, sensing=scenario.sensing())
        for key in ("arrival_time_s", "min_distance_m", "path_length_m", "heading_error_deg"):
            assert math.isclose(row[key], episode.metrics[key], abs_tol=1e-9), key
        assert row["path_length_m"] != straight["path_length_m"]
    with pytest.raises(ValueError, match="model must be one of cv, ct, imm, imm3, got 'kalman'"):
        sweep.run(["circle"], {}, seeds=1, model="kalman")
    with pytest.raises(ValueError, match="with perfect sensing it must be 'cv'"):
        sweep.run(["circle"], {}, seeds=1, perfect=True, model="ct")


def test_cli_prediction_model(tmp_path, capsys):
    assert main(["sweep", "--target", "circle", "--seeds", "1", "--prediction-model", "ct", "--output",
                 str(tmp_path / "r.csv"), "--processes", "1", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["prediction_model"] == "ct" and report["episodes"] == 1
    assert main(["sweep", "--prediction-model", "imm", "--perfect-sensing"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--prediction-model imm is the camera's estimator" in err[0], err
    with pytest.raises(SystemExit) as exc:
        main(["sweep", "--prediction-model", "kalman"])
    assert exc.value.code == 2
    assert "argument --prediction-model: invalid choice: 'kalman'" in capsys.readouterr().err
