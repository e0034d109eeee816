"""Table I: the direction of the paper's claim over seeded runs with the
camera and the EKF in the loop, the command's JSON and text, and the figures."""

import json
import xml.etree.ElementTree as ET

import pytest

from interception import ControllerConfig
from interception.comparison import experiments
from interception.comparison import compare
from interception.cli import main

SEEDS = 20


@pytest.fixture(scope="module")
def rows():
    return experiments.table_i(SEEDS, designs=("ours",), walkers=("straight", "sine-low"), progress=False)


def _pair(rows, walker):
    by = {r["prediction"]: r for r in rows if r["walker"] == walker}
    return by[True], by[False]


def _spread(with_, without, key):
    return (f"{key}: with {with_[key]['mean']:.3f} ± {with_[key]['std']:.3f}, "
            f"without {without[key]['mean']:.3f} ± {without[key]['std']:.3f} over {SEEDS} seeds")


@pytest.mark.parametrize("walker", ["straight", "sine-low"])
def test_prediction_gives_the_smaller_angle_error(rows, walker):
    """The paper's accuracy claim holds: the mean |approach-angle error| is
    smaller with prediction, by more than the spread of either."""
    with_, without = _pair(rows, walker)
    assert with_["arrived"] == without["arrived"] == SEEDS
    a, b = with_["approach_angle_error_deg"], without["approach_angle_error_deg"]
    assert a["mean"] + max(a["std"], b["std"]) < b["mean"], _spread(with_, without, "approach_angle_error_deg")
    assert with_["success_rate"] >= without["success_rate"]


@pytest.mark.parametrize("walker", ["straight", "sine-low"])
def test_prediction_arrives_later_here(rows, walker):
    """The paper's efficiency claim does not hold in this geometry, and the
    table says so: the person walks towards the robot's side of the room, so a
    robot aiming at where they are now meets them sooner (from the side, with
    the larger angle error); with prediction it first gets onto their path in
    front of them, which takes a few tenths of a second longer."""
    with_, without = _pair(rows, walker)
    a, b = with_["arrival_time_s"], without["arrival_time_s"]
    assert a["mean"] > b["mean"], _spread(with_, without, "arrival_time_s")
    assert experiments.claim(rows)[(walker, "ours")] == {"smaller_angle_error": True, "earlier_arrival": False}


def test_rows_carry_the_papers_numbers(rows):
    straight_with, straight_without = _pair(rows, "straight")
    assert straight_with["paper"] == {"approach_angle_error_deg": {"low": 0, "high": 0}, "arrival_time_s": 8}
    assert straight_without["paper"] == {"approach_angle_error_deg": {"low": 0, "high": 3}, "arrival_time_s": 14}
    text = experiments.table_text(rows)
    assert "0~3" in text and "earlier arrival NO" in text
    markdown = experiments.table_text(rows, markdown=True).splitlines()
    assert markdown[0].startswith("| walker |") and markdown[1].startswith("|---|")


def test_table_command_prints_the_json_rows(capsys):
    assert main(["table", "--seeds", "2", "--design", "ours", "--json"]) == 0
    out = capsys.readouterr()
    rows = json.loads(out.out)
    assert [(r["walker"], r["prediction"]) for r in rows] == [
        (w, p) for w in ("straight", "sine-low", "sine-high", "circle") for p in (True, False)]
    for r in rows:
        assert set(r) >= {"walker", "prediction", "approach_angle_error_deg", "arrival_time_s", "success_rate",
                          "paper"}
        assert set(r["approach_angle_error_deg"]) == set(r["arrival_time_s"]) == {"mean", "std"}
    assert "Table I" not in out.err  # the progress bar is shown on a terminal only


def test_table_refuses_one_seed(capsys):
    with pytest.raises(SystemExit) as info:
        main(["table", "--seeds", "1"])
    assert info.value.code == 2 and ">= 2" in capsys.readouterr().err


def test_figures_are_written_as_png_and_svg(tmp_path, capsys):
    assert main(["figures", str(tmp_path / "figs")]) == 0
    names = {p.name for p in (tmp_path / "figs").iterdir()}
    stems = ("fig4_angle_errors", "fig6_velocities", "fig7_distance_error", "fig8_alpha")
    assert names == {f"{s}.{e}" for s in stems for e in ("png", "svg")}
    for s in stems:
        assert (tmp_path / "figs" / f"{s}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert ET.parse(tmp_path / "figs" / f"{s}.svg").getroot().tag.endswith("svg")
    assert len(capsys.readouterr().out.splitlines()) == 8


# ---------------------------------------------------------------- the regression guard
#: Success with prediction (ours, camera + EKF, the continuous horizon, seeds 0-19),
#: measured on the Table I walkers, and the margin the guard allows: one seed in 20.
#: The time-to-go horizon measured 1.0, 1.0, 0.2, 0.7 on the same seeds.
MEASURED = {"straight": 1.0, "sine-low": 1.0, "sine-high": 0.6, "circle": 0.85}
MARGIN = 1 / SEEDS


@pytest.fixture(scope="module")
def all_rows():
    return experiments.table_i(SEEDS, designs=("ours",), progress=False)


@pytest.mark.parametrize("walker", sorted(MEASURED))
def test_success_with_prediction_holds_its_measured_rate(all_rows, walker):
    """Every run arrives, at no less than the measured success less one seed, and the
    robot never drives towards the person inside d_stop (the true distance)."""
    with_, without = _pair(all_rows, walker)
    assert with_["arrived"] == with_["runs"] == SEEDS
    assert with_["success_rate"] >= MEASURED[walker] - MARGIN, with_["success_rate"]
    for row in (with_, without):
        assert row["min_distance_robot_moving_m"] >= ControllerConfig().d_stop, (row["prediction"], row)


#: The same with the IMM (``--prediction-model imm``, the turn kept for ever, the
#: continuous horizon; seeds 0-19), and its mean |approach-angle error| on the circle
#: walker, deg: the one walker on which it gains clearly over the constant-velocity
#: EKF (85 %, 13.5 deg). Measured at 100, 100, 65 and 95 %; 11.4 deg.
MEASURED_IMM = {"straight": 1.0, "sine-low": 1.0, "sine-high": 0.65, "circle": 0.95}
CIRCLE_ANGLE_IMM = 11.4


@pytest.fixture(scope="module")
def imm_rows():
    # compare's rows: the same compiled episodes as test_batch_imm's compare test
    rows = compare.compare(sorted(MEASURED_IMM), tracks=[], interceptor_names=["ours"], seeds=SEEDS, model="imm")
    return {r["scenario"]: r for r in rows}


@pytest.mark.parametrize("walker", sorted(MEASURED_IMM))
def test_the_imm_holds_its_measured_rate(imm_rows, walker):
    """With the IMM every run arrives, at no less than the measured success less one
    seed, never inside d_stop (the true distance); on the circle within a degree of its
    measured mean angle error, below the constant-velocity EKF's."""
    row = imm_rows[walker]
    assert row["episodes"] == row["arrived"] == SEEDS
    assert row["success_rate"] >= MEASURED_IMM[walker] - MARGIN, row["success_rate"]
    assert row["min_distance_m"] >= ControllerConfig().d_stop
    if walker == "circle":
        assert row["approach_angle_error_deg"] <= CIRCLE_ANGLE_IMM + 1.0, row["approach_angle_error_deg"]
