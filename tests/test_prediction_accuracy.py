"""ADE/FDE of the predictors: the windows, the measure, synthetic people with
known answers, and the recorded scenes (the table of the book)."""


import numpy as np
import pytest

from interception.people import pedestrians
from interception.estimation import prediction_accuracy as pa
from interception.people.pedestrians import Track
from interception.people.walkers import CircleWalker, StraightWalker

def data_file(name):
    """A shipped recording, by its file name."""
    return pedestrians.recording(name.removesuffix(".obsmat.txt"))


def sampled(walker, seconds, period=pa.PERIOD, noise=0.0, seed=0):
    t = np.arange(0.0, seconds + 1e-9, period)
    xy = walker.states(t)[0] + np.random.default_rng(seed).normal(0.0, noise, (t.size, 2))
    return Track("synthetic", 0, t, xy, period / 10)  # 10 frames per sample, as the shipped files


def test_windows_are_every_run_of_twenty_regular_samples():
    tr = sampled(StraightWalker(), 0.4 * 39)  # 40 samples
    assert len(list(pa.windows(tr))) == 40 - 20 + 1
    first = next(pa.windows(tr))
    np.testing.assert_array_equal(first, tr.xy[:20])
    gap = Track("gap", 1, np.delete(tr.t, 12), np.delete(tr.xy, 12, axis=0), tr.frame_period_s)  # sample 12 missing
    assert len(list(pa.windows(gap))) == 27 - 20 + 1  # none in samples 0-11, 8 in 13-39
    assert list(pa.windows(sampled(StraightWalker(), 0.4 * 10))) == []


def test_summary_reads_the_right_columns():
    err = np.tile(np.arange(1.0, 13.0), (3, 1))
    s = pa.summary(err)
    assert s["windows"] == 3 and s["ADE"] == pytest.approx(6.5) and s["FDE"] == 12.0
    assert [s[f"at_{h:g}s"] for h in pa.HORIZONS] == [3.0, 6.0, 9.0, 12.0]


@pytest.mark.parametrize("name", pa.PREDICTORS)
def test_straight_walker_is_predicted_by_all(name):
    err = pa.errors([sampled(StraightWalker(speed=1.3, heading=0.4), 12.0, noise=0.0)], name)
    assert pa.summary(err)["FDE"] < 0.05


def test_turning_models_beat_constant_velocity_on_a_circle():
    """A person on a circle (0.3 rad/s): the turning EKF halves the final error of constant
    velocity; the IMM, which needs more than 3.2 s of track to believe in the turn, gains less."""
    tracks = [sampled(CircleWalker(speed=1.2, radius=4.0), 16.0, noise=0.03, seed=s) for s in range(3)]
    fde = {n: pa.summary(pa.errors(tracks, n))["FDE"] for n in pa.PREDICTORS}
    assert fde["ct"] < 0.5 * fde["cv-ekf"]
    assert fde["imm"] < fde["cv-ekf"]


def test_unknown_predictor():
    with pytest.raises(ValueError, match="predictor"):
        pa.predict("kalman", np.zeros((8, 2)))


# ---------------------------------------------------------------- recorded scenes
#: The book's table (windows, ADE, FDE in m): a regression guard of the estimators and the measure.
TABLE = {
    ("eth_hotel.obsmat.txt", "cv-last"): (1197, 0.344, 0.657),
    ("eth_hotel.obsmat.txt", "cv-ekf"): (1197, 0.278, 0.534),
    ("eth_hotel.obsmat.txt", "imm"): (1197, 0.253, 0.490),
    ("ucy_zara01.obsmat.txt", "cv-last"): (2234, 0.449, 0.999),
    ("ucy_zara01.obsmat.txt", "cv-ekf"): (2234, 0.474, 1.029),
    ("ucy_zara01.obsmat.txt", "imm"): (2234, 0.513, 1.086),
}


@pytest.mark.parametrize("file, name", sorted(TABLE))
def test_recorded_scenes_match_the_table(file, name):
    tracks = list(pedestrians.load(data_file(file)).values())
    s = pa.summary(pa.errors(tracks, name))
    windows, ade, fde = TABLE[(file, name)]
    assert s["windows"] == windows
    assert s["ADE"] == pytest.approx(ade, abs=5e-4) and s["FDE"] == pytest.approx(fde, abs=5e-4)


def test_command_line(tmp_path, capsys):
    import json

    lines = "\n".join(f"{10 * k} 1 {0.5 * k:.3f} 0 0 0 0 0" for k in range(24))
    path = tmp_path / "line.obsmat.txt"
    path.write_text(lines + "\n")
    assert pa.main([str(path), "--predictors", "cv-last", "imm"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["predictor"], r["windows"]) for r in rows] == [("cv-last", 5), ("imm", 5)]
    assert rows[0]["FDE"] < 1e-9
    with pytest.raises(SystemExit) as exit_:
        pa.main([str(tmp_path / "missing.txt")])
    assert exit_.value.code == 2
