"""interception compare: the rows, their intervals, the CLI."""

import json

import numpy as np
import pytest
from scipy import stats

from interception.people import pedestrians
from interception.simulation import scenarios
from interception.comparison import oracle
from interception.comparison import compare
from interception import cli

KEYS = {"interceptor", "scenario", "episodes", "success_rate", "oracle_success_rate", "arrival_time_s",
        "bound_time_s", "arrival_ratio_to_bound", "approach_angle_error_deg", "min_distance_m", "control_effort"}


def recording(name):
    """A shipped recorded file."""
    return pedestrians.recording(name.removesuffix(".obsmat.txt"))


@pytest.mark.parametrize("k, n", [(0, 10), (3, 10), (10, 10), (17, 20), (1, 1)])
def test_wilson_interval(k, n):
    ci = stats.binomtest(k, n).proportion_ci(0.95, method="wilson")
    assert compare.wilson(k, n) == pytest.approx((ci.low, ci.high), abs=1e-9)


def test_mean_interval():
    x = [1.0, 2.0, 4.0, 7.0]
    mean, half = compare.mean_ci(x)
    low, high = stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))
    assert mean == pytest.approx(3.5) and half == pytest.approx((high - low) / 2)
    assert compare.mean_ci([None]) == (None, None)


@pytest.fixture(scope="module")
def one_person(tmp_path_factory):
    """A recording of one person: the recorded scenario's, cut from its file."""
    rows = [line for line in pedestrians.RECORDED_TRACK.read_text().splitlines()
            if line.split() and float(line.split()[1]) == pedestrians.RECORDED_PERSON]
    path = tmp_path_factory.mktemp("track") / "person.obsmat.txt"
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.fixture(scope="module")
def rows(tmp_path_factory, one_person):
    with pytest.MonkeyPatch.context() as patch:
        # a fresh oracle cache, not a fresh build cache (a module-long one would recompile every chunk)
        cache = tmp_path_factory.mktemp("cache") / "oracle"
        patch.setattr(oracle, "cache_directory", lambda: cache)
        yield compare.compare(["straight"], tracks=[one_person], interceptor_names=("ours", "png"),
                              seeds=2, min_duration=8.0)


def test_rows(rows, one_person):
    assert [(r["interceptor"], r["scenario"]) for r in rows] == [
        ("ours", "straight"), ("ours", one_person.name),
        ("png", "straight"), ("png", one_person.name)]
    for r in rows:
        assert KEYS <= set(r)
        assert 0 <= r["success_rate"] <= 1
        low, high = r["success_rate_ci95"]
        assert low <= r["success_rate"] <= high
        assert r["min_distance_m"] >= 1.0  # d_stop
    synthetic, recorded = rows[0], rows[1]
    assert synthetic["episodes"] == 2 and synthetic["oracle_success_rate"] is None
    assert synthetic["arrival_ratio_to_bound"] == pytest.approx(synthetic["arrival_time_s"] / synthetic["bound_time_s"])
    assert synthetic["bound_time_s"] == pytest.approx(5.18, rel=0.01)
    assert recorded["episodes"] == 1 and recorded["oracle_success_rate"] == 1.0 and recorded["bound_time_s"] is None
    person = oracle.solve(scenarios.recorded(pedestrians.RECORDED_TRACK, pedestrians.RECORDED_PERSON, min_duration=8.0),
                          cache=False)
    assert recorded["arrival_ratio_to_bound"] == pytest.approx(recorded["arrival_time_s"] / person.time_s)
    text = compare.text(rows, markdown=True)
    assert "| ours |" in text and "no proof" in text


def test_cli_json_and_plots(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(oracle, "cache_directory", lambda: tmp_path / "oracle")
    assert cli.main(["compare", "--scenarios", "straight", "--interceptors", "pursuit", "--seeds", "1", "--json",
                     "--plots", str(tmp_path)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out) == 1 and KEYS <= set(out[0]) and out[0]["interceptor"] == "pursuit"
    assert (tmp_path / "compare_straight.png").stat().st_size > 10_000


@pytest.mark.parametrize("argv, word", [(["--interceptors", "lqr"], "interceptors"), (["--seeds", "0"], "seeds"),
                                        (["--scenarios", "nowhere"], "scenarios")])
def test_cli_bad_arguments(argv, word, capsys):
    with pytest.raises(SystemExit) as exit_:
        cli.main(["compare", *argv])
    assert exit_.value.code == 2
    err = capsys.readouterr().err
    assert word in err and len(err.strip().splitlines()) == 1


def test_cli_bad_file(capsys):
    assert cli.main(["compare", "--track", "/no/such/file", "--interceptors", "png"]) == 2
    err = capsys.readouterr().err
    assert "cannot be read" in err and len(err.strip().splitlines()) == 1


def test_shipped_recordings_have_people():
    """The default files have people with tracks of 12 s or more."""
    for name in compare.RECORDINGS:
        path = recording(name)
        assert len(pedestrians.people(path, compare.MIN_DURATION)) > 0


def test_table_and_pedestrians_run_on_the_batch_engine(monkeypatch):
    """Table I's and the pedestrian sweep's episodes run on the batch engine (the
    readable path is not called), with the readable path's figures to 1e-9."""
    from interception.comparison import experiments

    path = pedestrians.recording("eth_hotel")
    ids = pedestrians.people(path, 30.0)
    tasks = [(scenarios.recorded(path, p, seed=p, min_duration=30.0), None, False) for p in ids]
    tasks = [(s, s.controller, False) for s, _, _ in tasks]
    base = scenarios.get("sine-high")
    tasks += [(base.replace(seed=k), base.controller.replace(predict=k == 0), k == 1) for k in range(2)]
    want = experiments.run_many(tasks, 1, progress=False)

    def refuse(*args, **kwargs):
        raise AssertionError("the readable path ran")

    monkeypatch.setattr(experiments, "run_many", refuse)
    got = experiments.run_tasks(tasks, 1, progress=False)
    for a, b in zip(got, want):
        assert set(a) == set(b)
        for key, value in b.items():
            if isinstance(value, float):
                assert a[key] == pytest.approx(value, abs=1e-9), key
            else:
                assert a[key] == value, key
    report = experiments.pedestrian_sweep(path, 30.0, processes=1, progress=False)
    assert [p["person"] for p in report["people"]] == list(ids)
    assert [p["intercepted"] for p in report["people"]] == [r["intercepted"] for r in want[:len(ids)]]
    rows = experiments.table_i(3, designs=("ours",), walkers=("sine-high",), processes=1, progress=False)
    assert [r["runs"] for r in rows] == [3, 3]
    for r in rows:  # the intervals beside each figure, from the same function as compare's
        ci = stats.binomtest(round(r["success_rate"] * 3), 3).proportion_ci(0.95, method="wilson")
        assert r["success_rate_ci95"] == pytest.approx([ci.low, ci.high], abs=1e-9)
        mean, std, n = r["arrival_time_s"]["mean"], r["arrival_time_s"]["std"], r["arrived"]
        if n >= 2:
            low, high = stats.t.interval(0.95, n - 1, loc=mean, scale=std / np.sqrt(n))
            assert r["arrival_time_ci95_s"] == pytest.approx([low, high], rel=1e-9)
    text = experiments.table_text(rows)
    assert "95 % Wilson interval" in text and "[" in text.splitlines()[1]
    assert "95 % Wilson interval" in experiments.pedestrian_text(report)


def test_a_camera_with_latency_runs_on_the_batch_engine_up_to_its_ring(monkeypatch):
    """The batch engine replays late detections up to episode_step.LAG control
    steps: such episodes run there; a longer latency runs simulate."""
    from interception.batch import episode_step
    from interception.batch import batch
    from interception.comparison import experiments

    s = scenarios.get("straight").replace(duration=3.0)

    def late(latency):
        return s.replace(estimation=s.estimation.replace(camera=s.estimation.camera.replace(latency=latency)))
    replayed, beyond = late(0.1), late((episode_step.LAG + 1) * s.controller.T)
    with monkeypatch.context() as m:
        m.setattr(experiments, "run_many", lambda *a, **k: pytest.fail("the readable path ran"))
        [result] = experiments.run_tasks([(replayed, replayed.controller, False)], 1, progress=False)
    assert result["seed"] == replayed.seed
    monkeypatch.setattr(batch, "run", lambda *a, **k: pytest.fail("the batch engine ran"))
    [result] = experiments.run_tasks([(beyond, beyond.controller, False)], 1, progress=False)
    assert result["seed"] == beyond.seed
