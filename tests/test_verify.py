"""`interception verify`: the report's schema, the exit-status rule against the record, and the
checks by simulation of what the certificates and the safety proof claim."""

import json
import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import sympy as sp
from conftest import examples
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from derivations import lyapunov as lyap
from derivations import sampled as S
from derivations import safety as SF
from interception import cli
from derivations.certify import boxes as B
from derivations.certify import claims as C
from derivations.certify import report
from interception.control.controller import ControllerConfig, InterceptionController

ROOT = pathlib.Path(__file__).resolve().parent.parent
METHODS = {"proof", "certificate", "test"}
STATUSES = {"proven", "certified", "passed", "undecided", "failed"}

TINY = {"period_boxes": 50, "period_depth": 4, "period_targets": (0.02,), "period_gains": (),
        "period_gain_targets": (), "level_boxes": 50, "gains": ((1.5, 6.0),), "samples": 200, "policy_samples": 100,
        "deltas": (0.0,), "level_e_lo": (0.0,)}


@pytest.fixture(scope="module")
def quick_report():
    """The JSON report with tiny budgets and without running the errata's tests (the schema, not the figures)."""
    mp = pytest.MonkeyPatch()
    mp.setitem(C.BUDGETS, "quick", TINY)
    mp.setattr(C, "_run_tests", lambda ids: {})
    lines = []
    status = report.main(as_json=True, out=lines.append)
    mp.undo()
    return status, json.loads(lines[0])


def test_report_has_the_schema(quick_report):
    _, doc = quick_report
    assert set(doc) >= {"claims"}
    ids = [c["id"] for c in doc["claims"]]
    assert len(ids) == len(set(ids))
    for c in doc["claims"]:
        assert set(c) == {"id", "statement", "method", "status", "figures"}
        assert c["method"] in METHODS and c["status"] in STATUSES
        assert isinstance(c["statement"], str) and c["statement"]
        assert isinstance(c["figures"], dict)
    json.dumps(doc, allow_nan=False)  # strict JSON: no NaN or infinities


def test_every_claim_of_the_record_is_reported(quick_report):
    _, doc = quick_report
    record = report.load_record()
    assert record, "the committed record is missing"
    assert set(record) == {c["id"] for c in doc["claims"]}


def test_exit_status_is_one_only_when_an_established_claim_regresses(monkeypatch, tmp_path):
    made = [C.claim("a", "A.", "proof", "proven"), C.claim("b", "B.", "test", "passed"),
            C.claim("c", "C.", "certificate", "certified")]
    monkeypatch.setattr(C, "run", lambda thorough=False, run_tests=True, log=None: [dict(m) for m in made])
    monkeypatch.setattr(report, "RECORD", tmp_path / "record.json")
    (tmp_path / "record.json").write_text(json.dumps({"a": "proven", "b": "passed", "c": "certified"}))
    assert report.main(out=lambda s: None) == 0
    made[1]["status"] = "failed"  # a test that fails is reported, but is not a regression of the record
    assert report.main(out=lambda s: None) == 0
    made[2]["status"] = "undecided"  # a certificate lost
    out = []
    assert report.main(out=out.append) == 1
    assert "REGRESSED" in out[0] and "c" in out[0].split("regressed")[-1]
    made[2]["status"] = "certified"
    made.pop(0)  # a proven claim that is no longer reported at all
    assert report.main(out=lambda s: None) == 1


def test_cli_verify_exits_two_without_flint(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "flint", None)
    assert cli.main(["verify"]) == 2
    assert "python-flint" in capsys.readouterr().err


# ------------------------------------------------------------------ checks by simulation
_V1 = sp.lambdify(S.hold_rate_args, S.V_moved, "numpy")


def test_V_grows_for_some_period_well_above_the_shipped_one():
    """The sampled-loop claim is not vacuous: a sample ten times the shipped T increases V from some
    states outside the neighbourhood (that the robot cannot cross the goal within)."""
    d = C.defaults()
    rng = np.random.default_rng(0)
    n = 400_000
    T = 10 * d["T"]
    e = rng.uniform(d["v_max"] * T / 0.9, 3.0, n)
    al = rng.uniform(-np.pi, np.pi, n) * rng.choice([1.0, 0.05], n)
    th = rng.uniform(-np.pi, np.pi, n)
    vt = rng.uniform(0, 2, n)
    V0 = 0.5 * (e ** 2 + al ** 2 + th ** 2)
    grew = _V1(e, al, th, vt, T, d["k1"], d["k2"], d["v_max"], d["omega_max"]) > V0 * (1 + 1e-12)
    assert np.any(grew)


def _certified_period():
    """The T_max of the committed thorough run (the shipped T if none is committed)."""
    path = ROOT / "derivations" / "certify" / "thorough.json"
    if path.exists():
        for c in json.loads(path.read_text())["claims"]:
            if c["id"] == "sampled-loop-certificate" and c["status"] == "certified":
                return c["figures"]["T_max"]
    return C.defaults()["T"]


@settings(max_examples=examples(60))
@given(e=st.floats(0.05, 15), al=st.floats(-math.pi, math.pi), th=st.floats(-math.pi, math.pi),
       vt=st.floats(0, 2), frac=st.floats(0.01, 1))
def test_V_never_grows_over_a_certified_sample_outside_the_neighbourhood(e, al, th, vt, frac):
    """Hypothesis-drawn states of the certificate's region (outside N) over a sample of up to the
    certified T_max, fixed goal: V does not grow (the exact flow in floating point)."""
    d = C.defaults()
    e0, a0 = C.PERIOD_REGION["excluded"]
    if e < e0 and abs(al) < a0:
        al = math.copysign(a0, al if al else 1.0)
    T = frac * _certified_period()
    V0 = 0.5 * (e ** 2 + al ** 2 + th ** 2)
    assert _V1(e, al, th, vt, T, d["k1"], d["k2"], d["v_max"], d["omega_max"]) <= V0 * (1 + 1e-12)


def _moving_goal_episode(delta, rng, steps=3000, dt=0.002, e_min=None):
    """The error system (13) with a goal moving at speed <= delta (heading fixed), closed by the
    saturated eq. (14); returns the trajectory of (e, alpha, theta_e, V)."""
    from derivations import control as ctl
    from derivations import error_system as es
    from derivations.symbols import alpha, e, k1, k2, omega, omega_max, sigma, theta_e, v, v_max, vt_norm

    rates = [es.moving_goal_rates[k].subs(sigma, alpha - theta_e) for k in ("e", "alpha", "theta_e")]
    args = (e, alpha, theta_e, v, omega, es.u1, es.u2, es.omega_star)
    f = sp.lambdify(args, rates, "numpy")
    law = sp.lambdify((e, alpha, theta_e, vt_norm, k1, k2, v_max, omega_max),
                      [S.held["v"], S.held["omega"]], "numpy")
    dd = C.defaults()
    x = np.array([rng.uniform(0.5, 2.5), rng.uniform(-3, 3), rng.uniform(-3, 3)])
    vt = rng.uniform(0, 2)
    heading = rng.uniform(-np.pi, np.pi)
    out = []
    for _ in range(steps):
        heading += rng.normal(0, 0.3)
        u = delta * np.array([np.cos(heading), np.sin(heading)])
        vc, wc = law(*x, vt, dd["k1"], dd["k2"], dd["v_max"], dd["omega_max"])
        x = x + dt * np.array(f(*x, vc, wc, u[0], u[1], 0.0), dtype=float)
        out.append((*x, 0.5 * float(x @ x)))
        if x[0] < (dd["e_switch"] if e_min is None else e_min) or x[0] > C.LEVEL_E_MAX:
            break
    return np.array(out)


@pytest.fixture(scope="module")
def level():
    """c(delta) for delta = 0.05 m/s, certified with a small budget (an upper bound, so sound)."""
    budget = dict(C.BUDGETS["quick"], deltas=(0.05,), level_boxes=3000, level_e_lo=(0.0,))
    return C.moving_goal(budget)[0]["figures"]["table"][0]


@pytest.fixture(scope="module")
def level_away():
    """c(delta) for delta = 0.02 m/s on the part of the box with e >= 1 m (small budget: an upper bound)."""
    budget = dict(C.BUDGETS["quick"], deltas=(0.02,), level_boxes=3000, level_e_lo=(1.0,))
    return C.moving_goal(budget)[0]["figures"]["table"][0]


@settings(max_examples=examples(8))
@given(seed=st.integers(0, 10_000))
def test_away_from_the_goal_no_episode_leaves_the_certified_level_once_inside(level_away, seed):
    """With e >= e_min the errors leave {V <= c} only through e < e_min: episodes stop there."""
    c = level_away["c"]
    traj = _moving_goal_episode(level_away["delta"], np.random.default_rng(seed), e_min=level_away["e_min"])
    inside = np.nonzero(traj[:, 3] <= c)[0]
    if inside.size:
        after = traj[inside[0]:]
        assert np.all(after[:, 3] <= c * (1 + 1e-9))


@settings(max_examples=examples(8))
@given(seed=st.integers(0, 10_000))
def test_no_episode_leaves_the_certified_level_once_inside(level, seed):
    c = level["c"]
    traj = _moving_goal_episode(level["delta"], np.random.default_rng(seed))
    inside = np.nonzero(traj[:, 3] <= c)[0]
    if inside.size:
        after = traj[inside[0]:]
        assert np.all(after[:, 3] <= c * (1 + 1e-9))


def _robot_step(pose, v, omega, T):
    x, y, th = pose
    half = omega * T / 2
    chord = v * T * np.sinc(half / np.pi)
    return np.array([x + chord * np.cos(th + half), y + chord * np.sin(th + half), th + omega * T])


def _approach(seed, walk, bias, eps, steps=1500):
    """The controller fed distances off by eps (bias "over": the robot thinks it is farther; "random":
    uniform in [-eps, eps]). Returns the smallest true distance after a step that started outside
    d_stop, measured to where the person was at the sample (the robot's own motion)."""
    rng = np.random.default_rng(seed)
    cfg = ControllerConfig()
    ctrl = InterceptionController(cfg)
    pose = np.array([0.0, 0.0, rng.uniform(-np.pi, np.pi)])
    person = np.array([rng.uniform(3, 6), rng.uniform(-3, 3)])
    vel = {"still": np.zeros(2), "towards": -0.4 * person / np.linalg.norm(person),
           "across": np.array([0.0, 0.8])}[walk]
    closest = math.inf
    for _ in range(steps):
        rel = person - pose[:2]
        c, s = np.cos(pose[2]), np.sin(pose[2])
        xi = np.array([c * rel[0] + s * rel[1], -s * rel[0] + c * rel[1]])
        vR = np.array([c * vel[0] + s * vel[1], -s * vel[0] + c * vel[1]])
        d = np.linalg.norm(xi)
        err = eps if bias == "over" else rng.uniform(-eps, eps)
        xi_est = xi * (d + err) / d
        cmd = ctrl(float(xi_est[0]), float(xi_est[1]), float(vR[0]), float(vR[1]))
        new = _robot_step(pose, cmd.v, cmd.omega, cfg.T)
        if d >= cfg.d_stop:
            closest = min(closest, float(np.linalg.norm(person - new[:2])))
        pose = new
        person = person + vel * cfg.T
    return closest


def _eps_star():
    cfg = ControllerConfig()
    values = {SF.d_stop: cfg.d_stop, SF.stop_margin: cfg.stop_margin, SF.e_switch: cfg.e_switch,
              SF.v_max: cfg.v_max, SF.T: cfg.T, SF.brake: cfg.brake}
    return float(SF.eps_star.subs(values)), cfg


@settings(max_examples=examples(12))
@given(seed=st.integers(0, 10_000), walk=st.sampled_from(["still", "towards", "across"]),
       bias=st.sampled_from(["over", "random"]))
def test_distance_errors_up_to_eps_star_never_bring_the_robot_inside_d_stop(seed, walk, bias):
    eps_star, cfg = _eps_star()
    closest = _approach(seed, walk, bias, 0.999 * eps_star)
    assert closest >= cfg.d_stop - 1e-12
    if walk == "still" and bias == "over":  # the robot did arrive: the stop is what held it
        assert closest <= cfg.d_stop + 0.05


@pytest.mark.parametrize("seed", [0, 1])
def test_beyond_eps_star_the_robot_comes_inside_by_at_most_the_excess(seed):
    eps_star, cfg = _eps_star()
    eps = eps_star + 0.1
    closest = _approach(seed, "still", "over", eps)
    assert closest < cfg.d_stop  # the tolerance is tight: beyond it the stop is late
    assert closest >= cfg.d_stop - (eps - eps_star) - 1e-12


# ------------------------------------------------------------------ the thorough profile
def test_the_thorough_profile_really_scales_the_example_counts(tmp_path):
    """Under HYPOTHESIS_PROFILE=thorough a property written with examples(5) runs >= 10^4 examples."""
    (tmp_path / "test_count.py").write_text(
        "from conftest import examples\n"
        "from hypothesis import given, settings, strategies as st\n"
        "CALLS = []\n"
        "@settings(max_examples=examples(5))\n"
        "@given(st.integers())\n"
        "def test_count(i):\n"
        "    CALLS.append(i)\n"
        "def test_zz_counted():\n"
        "    assert len(CALLS) >= 10_000, len(CALLS)\n")
    (tmp_path / "conftest.py").write_text((ROOT / "tests" / "conftest.py").read_text())
    env = dict(os.environ, HYPOTHESIS_PROFILE="thorough")
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
                         env=env, capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 0, run.stdout + run.stderr
    env["HYPOTHESIS_PROFILE"] = "dev"
    run = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(tmp_path)],
                         env=env, capture_output=True, text=True, cwd=tmp_path)
    assert run.returncode == 1 and "5" in run.stdout  # dev: 5 examples, so the count check fails


def test_a_saved_report_is_read_only_for_the_inputs_it_was_made_from(monkeypatch, tmp_path):
    """``verify --save`` writes the report with the hash of its inputs; ``load_saved`` returns it while
    the inputs are unchanged and refuses it after any input changes or for another profile (the book
    then runs verify itself)."""
    for top in report.INPUTS:
        (tmp_path / top).mkdir()
        (tmp_path / top / "a.py").write_text(f"# {top}\n")
    made = [C.claim("a", "A.", "proof", "proven")]
    monkeypatch.setattr(C, "run", lambda thorough=False, run_tests=True, log=None: [dict(m) for m in made])
    monkeypatch.setattr(report, "inputs_key", lambda root=None, _k=report.inputs_key: _k(tmp_path))
    monkeypatch.setattr(report, "RECORD", tmp_path / "record.json")
    (tmp_path / "record.json").write_text(json.dumps({"a": "proven"}))
    saved = tmp_path / "build" / "verify-quick.json"
    assert report.main(out=lambda s: None, save=saved) == 0
    doc = report.load_saved(saved)
    assert doc is not None and doc["claims"] == made and doc["regressed"] == [] and doc["profile"] == "quick"
    assert report.load_saved(saved, profile="thorough") is None
    (tmp_path / "tests" / "a.py").write_text("# changed\n")
    assert report.load_saved(saved) is None
    assert report.load_saved(tmp_path / "missing.json") is None


def test_the_inputs_key_covers_the_derivations_the_package_and_the_tests():
    assert set(report.INPUTS) == {"derivations", "interception", "tests"}
    assert report.inputs_key() == report.inputs_key(ROOT) and len(report.inputs_key()) == 64


def test_cli_verify_save_is_passed_to_the_report(monkeypatch, tmp_path):
    seen = {}
    monkeypatch.setattr(report, "main", lambda **kw: seen.update(kw) or 0)
    assert cli.main(["verify", "--save", str(tmp_path / "r.json")]) == 0
    assert seen["save"] == str(tmp_path / "r.json") and seen["as_json"] is False


_MOVED_BY = sp.lambdify((S.e, S.alpha, S.theta_e, S.v, S.omega, S.s), [S.moved[k] for k in ("e", "alpha", "theta_e")],
                        "math")


@pytest.fixture(scope="module")
def growth():
    return {r["e_min"]: r for r in C.motion_limits()[0]["figures"]["table"]}


@settings(max_examples=examples(60))
@given(e=st.floats(0.05, 15), al=st.floats(-math.pi, math.pi), th=st.floats(-math.pi, math.pi),
       v=st.floats(-1, 1), w=st.floats(-1, 1), frac=st.floats(0.01, 1))
def test_V_grows_by_at_most_the_certified_step_bound_under_any_limited_command(growth, e, al, th, v, w, frac):
    """Whatever commands within the limits a rate limit holds for a sample (up to T), V grows by at
    most the certified step bound of the largest e_min below the state's distance (exact flow)."""
    d = C.defaults()
    v, w, T = v * d["v_max"], w * d["omega_max"], frac * d["T"]
    e_min = max(m for m in growth if m <= e)
    e1, a1, t1 = _MOVED_BY(e, al, th, v, w, T)
    grew = 0.5 * (e1 ** 2 + a1 ** 2 + t1 ** 2) - 0.5 * (e ** 2 + al ** 2 + th ** 2)
    assert grew <= growth[e_min]["rate_bound"] * T + 1e-9


def test_the_growth_bound_is_linear_in_the_commands_and_brackets_a_seen_rate(growth):
    from derivations import rate_limits as RL

    assert sp.expand(RL.linear_residual) == 0
    for r in growth.values():
        assert 0 < r["rate_seen"] <= r["rate_bound"] <= 1.02 * r["rate_seen"] + 1e-9
    bounds = [growth[m]["rate_bound"] for m in sorted(growth)]
    assert bounds == sorted(bounds, reverse=True)  # a larger e_min, a smaller box: never a larger bound


# ------------------------------------------------------------------ the T_max(k1, k2) record
from derivations.certify import periods as P  # noqa: E402

_PERIODS = P.load()


def test_the_period_table_is_current():
    """The committed T_max(k1, k2) record was made by the certificate as it is now (the hash of its
    printed ball functions and of the certifier's sources), for the shipped limits and region, on
    the grid of gains; rerun ``python -m derivations.certify.periods`` when this fails."""
    assert _PERIODS is not None, "derivations/certify/periods.json is missing"
    d = C.defaults()
    assert _PERIODS["key"] == P.key(), "the certificate changed since periods.json was made"
    assert _PERIODS["limits"] == {"v_max": d["v_max"], "omega_max": d["omega_max"]}
    assert _PERIODS["region"] == json.loads(json.dumps({**C.PERIOD_REGION, "e_min": d["e_switch"]}))
    assert [(r["k1"], r["k2"]) for r in _PERIODS["rows"]] == P.gains(d)
    assert _PERIODS["budget"] == P.BUDGET
    for r in _PERIODS["rows"]:
        certified = [t["T"] for t in r["trials"] if t["certified"]]
        failed = [t["T"] for t in r["trials"] if not t["certified"]]
        assert r["T_max"] == max(certified, default=0.0)
        assert r["T_not_certified"] == min(failed, default=None)
        assert r["T_not_certified"] is None or r["T_not_certified"] > r["T_max"]


def test_the_defaults_period_in_the_table_covers_the_shipped_one():
    d = C.defaults()
    row = next(r for r in _PERIODS["rows"] if (r["k1"], r["k2"]) == (d["k1"], d["k2"]))
    assert row["T_max"] >= d["T"]


_ROWS = [r for r in (_PERIODS or {"rows": []})["rows"] if r["T_max"] > 0]


@settings(max_examples=examples(60))
@given(i=st.integers(0, max(len(_ROWS) - 1, 0)), e=st.floats(0.05, 15), al=st.floats(-math.pi, math.pi),
       th=st.floats(-math.pi, math.pi), vt=st.floats(0, 2), frac=st.floats(0.9, 1))
def test_V_never_grows_just_below_each_certified_period_of_the_table(i, e, al, th, vt, frac):
    """For each gain pair of the record, hypothesis-drawn states outside N over a sample of just below
    (90-100 % of) its certified T_max: V does not grow (the exact flow in floating point)."""
    assume(_ROWS)
    r, d = _ROWS[i], C.defaults()
    e0, a0 = C.PERIOD_REGION["excluded"]
    if e < e0 and abs(al) < a0:
        al = math.copysign(a0, al if al else 1.0)
    V0 = 0.5 * (e ** 2 + al ** 2 + th ** 2)
    assert _V1(e, al, th, vt, frac * r["T_max"], r["k1"], r["k2"], d["v_max"], d["omega_max"]) <= V0 * (1 + 1e-12)


# ------------------------------------------------------------------ the thorough record
_THOROUGH = json.loads(report.THOROUGH.read_text()) if report.THOROUGH.exists() else None
_CERTIFICATES = ("sampled-loop-certificate", "moving-goal-level", "motion-limits")


def test_the_thorough_record_is_current():
    """``thorough.json`` was made by the certificates as they are now (the hash of the printed ball
    functions, of the certifier's sources and of the budget) with the thorough budget; rerun
    ``interception verify --thorough --write-record`` when this fails."""
    assert _THOROUGH is not None, "derivations/certify/thorough.json is missing"
    budget = C.BUDGETS["thorough"]
    assert _THOROUGH["budget"] == json.loads(json.dumps(budget))
    assert _THOROUGH["key"] == C.certificate_key(budget), "the certificates changed since thorough.json was made"
    assert [c["id"] for c in _THOROUGH["claims"]] == list(_CERTIFICATES)


def test_the_certificate_key_covers_the_budget_and_the_certifier(monkeypatch, tmp_path):
    budget = C.BUDGETS["thorough"]
    key = C.certificate_key(budget)
    assert C.certificate_key({**budget, "level_boxes": budget["level_boxes"] + 1}) != key
    here, copy = pathlib.Path(C.__file__).parent, tmp_path / "certify"
    copy.mkdir()
    for name in C.CERTIFIER_CODE:  # the same sources elsewhere give the same key; a change, another
        (copy / name).write_bytes((here / name).read_bytes())
    monkeypatch.setattr(C, "__file__", str(copy / "claims.py"))
    assert C.certificate_key(budget) == key
    for name in C.CERTIFIER_CODE:
        original = (copy / name).read_bytes()
        (copy / name).write_bytes(original + b"\n# changed\n")
        assert C.certificate_key(budget) != key, name
        (copy / name).write_bytes(original)


def test_the_thorough_record_agrees_with_itself_and_the_record():
    """Each attempt of the sampled loop is certified exactly when every box is proven, T_max is the
    last certified period before the first that is not, the level table has a row per (e_min,
    delta) of the budget, and every certificate established in record.json is so in the thorough
    record too."""
    claims = {c["id"]: c for c in _THOROUGH["claims"]}
    budget = _THOROUGH["budget"]
    f = claims["sampled-loop-certificate"]["figures"]
    t_max = 0.0
    for a in f["attempts"]:
        assert a["certified"] == (a["boxes_undecided"] == 0)
        if a["certified"]:
            assert a["proven_volume_fraction"] == pytest.approx(1.0)
            t_max = a["T"]
    assert [a["T"] for a in f["attempts"]] == budget["period_targets"][:len(f["attempts"])]
    assert all(a["certified"] for a in f["attempts"][:-1])
    assert f["T_max"] == t_max
    assert [[r["k1"], r["k2"]] for r in f["table"]] == [list(g) for g in budget["period_gains"]]
    d = C.defaults()
    rows = claims["moving-goal-level"]["figures"]["table"]
    assert [(r["e_min"], r["delta"]) for r in rows] == [
        (max(d["e_switch"], lo), delta) for lo in budget["level_e_lo"] for delta in sorted(budget["deltas"])]
    record = report.load_record()
    for i in _CERTIFICATES:
        if record.get(i) in report.ESTABLISHED:
            assert claims[i]["status"] in report.ESTABLISHED, i
