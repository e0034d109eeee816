"""The minimum-time oracle: the independent figure, its certificate, the bound it is, the cache."""

import numpy as np
import pytest

from interception.simulation import simulation
from interception.simulation import scenarios
from interception.comparison import oracle
from interception import interceptors


@pytest.fixture(autouse=True)
def _cache(tmp_path, monkeypatch):
    # the oracle's own cache only: the compiled libraries stay shared with the other tests
    monkeypatch.setattr(oracle, "cache_directory", lambda: tmp_path / "oracle")


@pytest.fixture(scope="module")
def straight():
    return {mode: oracle.solve(scenarios.get("straight"), mode, cache=False) for mode in oracle.MODES}


def test_straight_agrees_with_the_independent_computation(straight):
    """v_max 1.0, omega_max 1.5, a 1.17 m band, head-on: 5.18 s (computed independently)."""
    r = straight["pose"]
    assert oracle.band(scenarios.get("straight").controller) == pytest.approx(1.17)
    assert r.found and r.certified
    assert r.time_s == pytest.approx(5.18, rel=0.01)
    (_, coarse), (n, fine) = r.refinement[-2:]
    assert n == r.intervals
    assert abs(fine - coarse) <= oracle.REFINE_TOLERANCE * fine


def test_the_controls_simulated_exactly_reach_the_arrival_pose(straight):
    r = straight["pose"]
    error = oracle.certificate_error(scenarios.get("straight"), "pose", r.controls, r.time_s)
    assert error[0] < 1e-3 and error[1] < 1e-3
    end = oracle.path(r)[-1]
    person, velocity = scenarios.get("straight").walker.state(r.time_s)
    offset = end[:2] - person
    assert np.hypot(*offset) == pytest.approx(oracle.band(scenarios.get("straight").controller), abs=1e-3)
    u, o = velocity / np.hypot(*velocity), offset / np.hypot(*offset)
    assert u[0] * o[1] - u[1] * o[0] == pytest.approx(0, abs=1e-3)  # on the walking direction
    assert np.hypot(*offset) > 0 and offset @ velocity > 0  # in front of the person


def test_the_certificate_rejects_other_controls(straight):
    """Controls that do not get there, or exceed the limits, are no certificate."""
    s, r = scenarios.get("straight"), straight["pose"]
    controls = np.array(r.controls)
    slower = controls * [0.9, 1.0]
    assert oracle.certificate_error(s, "pose", slower, r.time_s)[0] > 0.1
    too_fast = controls * [1.05, 1.0]
    assert oracle.certificate_error(s, "pose", too_fast, r.time_s) == [np.inf, np.inf]


def test_the_bound_relaxes_the_pose(straight):
    assert straight["bound"].certified
    assert straight["bound"].time_s <= straight["pose"].time_s


@pytest.mark.parametrize("name", interceptors.NAMES)
def test_no_controller_beats_the_oracle(straight, name):
    """An interception is feasible for the relaxed problem, so its arrival is not earlier
    than the bound (up to the oracle's grid tolerance)."""
    s = scenarios.get("straight")
    spec = interceptors.get(name)
    options = {"realtime": False} if name == "mpc" else {}
    for perfect in (True, False):
        ep = simulation.simulate(s, spec.configure(s.controller), sensing=s.sensing(perfect),
                                 controller=spec.controller(s.controller, **options))
        if ep.metrics["intercepted"]:
            assert ep.metrics["arrival_time_s"] >= straight["bound"].time_s * (1 - oracle.REFINE_TOLERANCE)


def test_a_recorded_person_is_reached_before_the_track_ends():
    s = scenarios.get("recorded")
    r = oracle.solve(s)
    assert r.certified and r.reached and r.time_s <= s.duration
    # with too little time to come within the band even driving straight: proven out of reach
    person, _ = s.walker.states(np.array([0.0]))
    gap = np.hypot(*(person[0] - s.robot_start[:2])) - oracle.band(s.controller)
    short = oracle.solve(s, horizon=0.3 * gap)
    assert not short.reached and short.out_of_reach and short.time_s is None


def test_a_failure_is_not_a_proof(monkeypatch):
    """When no initial guess converges, the result says so and claims nothing more."""
    monkeypatch.setattr(oracle, "_one", lambda *args: None)
    r = oracle.solve(scenarios.get("straight"), cache=False)
    assert not r.found and not r.reached and not r.out_of_reach and "not a proof" in r.message


def test_cache(tmp_path):
    s = scenarios.get("recorded")
    first = oracle.solve(s)
    files = list((tmp_path / "oracle").glob("*.json"))
    assert len(files) == 1
    again = oracle.solve(s)
    assert again == first
    moved = oracle.solve(s.replace(robot_start=(s.robot_start[0] + 0.5, *s.robot_start[1:])))
    assert len(list((tmp_path / "oracle").glob("*.json"))) == 2 and moved.time_s != first.time_s


@pytest.mark.parametrize("kwargs, match", [({"mode": "fast"}, "mode"), ({"horizon": -1.0}, "horizon"),
                                           ({"horizon": float("nan")}, "horizon")])
def test_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        oracle.solve(scenarios.get("straight"), cache=False, **kwargs)
