"""The recordings' oracles as a record: current, reproduced by the oracle, read by compare."""

import dataclasses

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from conftest import examples
from interception.comparison import oracle
from interception.comparison import compare
from interception.comparison import oracle_record


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    monkeypatch.setattr(oracle, "cache_directory", lambda: tmp_path / "oracle")


@pytest.fixture(scope="module")
def listed():
    return oracle_record.people()


@pytest.fixture(scope="module")
def record():
    return oracle_record.load()


def test_the_record_is_current(listed, record):
    """Every recorded person has an entry under today's key (recording, limits, settings,
    source), and nothing else is kept: else `interception compare --recompute`."""
    keys = {oracle_record.key(s): (name, p) for name, p, s in listed}
    assert len(keys) == len(listed) == 24 + 81
    stale = sorted(set(keys) - set(record))
    assert not stale, f"{len(stale)} recorded people have no current entry (run `interception compare --recompute`)"
    assert set(record) == set(keys)
    for k, (name, p) in keys.items():
        assert (record[k]["recording"], record[k]["person"]) == (name, p)


def test_the_key_moves_with_the_limits_the_path_and_the_source(listed, monkeypatch):
    _, _, s = listed[0]
    k = oracle_record.key(s)
    assert oracle_record.key(s.replace(controller=s.controller.replace(v_max=0.9))) != k
    assert oracle_record.key(s.replace(robot_start=(s.robot_start[0] + 0.01, *s.robot_start[1:]))) != k
    assert oracle_record.key(s, "bound") != k
    monkeypatch.setattr(oracle_record, "source_hash", lambda: "another oracle")
    assert oracle_record.key(s) != k


@settings(max_examples=examples(3))
@given(st.data())
def test_drawn_entries_are_what_the_oracle_solves(listed, record, data):
    """Solved anew, a drawn person gives the recorded answer (time to the oracle's refinement tolerance)."""
    name, p, s = data.draw(st.sampled_from(listed), label="person")
    want = record[oracle_record.key(s)]
    got = oracle.solve(s, cache=False)
    assert (got.found, got.certified, got.reached, got.out_of_reach) == \
        (want["found"], want["certified"], oracle.OracleResult(**{f: want[f] for f in oracle_record.FIELDS}).reached,
         want["out_of_reach"]), (name, p)
    if want["time_s"] is None:
        assert got.time_s is None
    else:
        assert got.time_s == pytest.approx(want["time_s"], rel=oracle.REFINE_TOLERANCE), (name, p)
        assert got.horizon_s == pytest.approx(want["horizon_s"], abs=1e-12)


def test_compare_reads_the_record_and_solves_the_rest(listed, monkeypatch):
    """Recorded people come from the record (no solve); any other scenario is solved."""
    solved = []

    def solve(scenario, *args, **kwargs):
        solved.append(scenario.name)
        return oracle.OracleResult(scenario.name, "pose", False, False, None, scenario.duration, 0)

    monkeypatch.setattr(oracle, "solve", solve)
    people = [s for _, _, s in listed[:3]]
    other = people[0].replace(controller=people[0].controller.replace(v_max=0.9))
    got = compare.oracles([*people, other], processes=1)
    assert solved == [other.name]
    for s, r in zip(people, got):
        assert dataclasses.asdict(r) == dataclasses.asdict(oracle_record.lookup(s))
        assert r.pose == [] and r.controls == []
    assert compare.oracles(people, processes=1, record=False) and solved == [other.name] + [s.name for s in people]


def test_recompute_writes_a_record_that_lookup_reads(listed, record, tmp_path, monkeypatch):
    few = listed[:1]
    monkeypatch.setattr(oracle_record, "people", lambda min_duration=None: few)
    path = tmp_path / "oracles.json"
    assert oracle_record.recompute(processes=1, path=path) == 1
    (name, p, s), = few
    written = oracle_record.load(path)
    assert list(written) == [oracle_record.key(s)]
    assert (written[oracle_record.key(s)]["recording"], written[oracle_record.key(s)]["person"]) == (name, p)
    got, want = oracle_record.lookup(s, path=path), oracle_record.lookup(s)
    assert got.certified == want.certified and got.time_s == pytest.approx(want.time_s, rel=oracle.REFINE_TOLERANCE)


def test_cli_recompute_rewrites_the_record_first(monkeypatch, capsys):
    from interception import cli

    calls = []
    monkeypatch.setattr(oracle_record, "recompute", lambda processes, progress: calls.append(processes) or 105)
    monkeypatch.setattr(compare, "compare", lambda *args, **kwargs: calls.append("compare") or [])
    assert cli.main(["compare", "--recompute", "--processes", "3", "--scenarios", "straight", "--json"]) == 0
    assert calls == [3, "compare"]
    assert "105 oracles recorded in" in capsys.readouterr().err
