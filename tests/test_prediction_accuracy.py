"""ADE/FDE of the predictors: the windows, the measure, synthetic people with
known answers, and the recorded scenes (the table of the book)."""

import pathlib

import numpy as np
import pytest

from interception import pedestrians
from interception import prediction_accuracy as pa
from interception.pedestrians import Track
from interception.walkers import CircleWalker, StraightWalker

DATA = pathlib.Path(pedestrians.__file__).resolve().parent / "data"


def data_file(name):
    path = DATA / name
    if not path.exists():
        pytest.skip(f"recorded pedestrians not found at {path}")
    return path


def sampled(walker, seconds, period=pa.PERIOD, noise=0.0, seed=0):
    t = np.arange(0.0, seconds + 1e-9, period)
    xy = walker.states(t)[0] + np.random.default_rng(seed).normal(0.0, noise, (t.size, 2))
    return Track("synthetic", 0, t, xy)


def test_windows_are_every_run_of_twenty_regular_samples():
    tr = sampled(StraightWalker(), 0.4 * 39)  # 40 samples
    assert len(list(pa.windows(tr))) == 40 - 20 + 1
    first = next(pa.windows(tr))
    np.testing.assert_array_equal(first, tr.xy[:20])
    gap = Track("gap", 1, np.delete(tr.t, 12), np.delete(tr.xy, 12, axis=0))  # sample 12 missing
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
    tracks = [sampled(CircleWalker(speed=1.2, radius=4.0), 16.0, noise=0.03, seed=s) for s in range(3)]
    fde = {n: pa.summary(pa.errors(tracks, n))["FDE"] for n in pa.PREDICTORS}
    assert fde["ct"] < 0.5 * fde["cv-ekf"]
    assert fde["imm"] < 0.5 * fde["cv-ekf"]


def test_unknown_predictor():
    with pytest.raises(ValueError, match="predictor"):
        pa.predict("kalman", np.zeros((8, 2)))


# ---------------------------------------------------------------- recorded scenes
#: The book's table (ADE, FDE in m), as measured when the IMM's parameters were chosen.
TABLE = {
    ("eth_hotel.obsmat.txt", "cv-last"): (0.344, 0.657),
    ("ucy_zara01.obsmat.txt", "cv-last"): (0.449, 0.999),
}


@pytest.mark.parametrize("file, name", sorted(TABLE))
def test_recorded_scenes_match_the_table(file, name):
    tracks = list(pedestrians.load(data_file(file)).values())
    s = pa.summary(pa.errors(tracks, name))
    assert (round(s["ADE"], 3), round(s["FDE"], 3)) == TABLE[(file, name)]
