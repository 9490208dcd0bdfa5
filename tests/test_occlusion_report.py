"""Accuracy against occlusion: the bins of the invisible surface percentage, their table, and
the figure drawn from evaluations already run."""

import json

import numpy as np
import pytest

from perception import occlusion
from perception.evaluation.occlusion_report import choose, read_rows
from perception.evaluation.pose_evaluation import hidden_percent, occlusion_curve
from perception.segmentation.evaluation import by_visible_fraction


def _row(hidden: float, error: float, visib: float = 0.5) -> dict:
    return {"invisib_surface": hidden, "visib_fract": visib, "add_s": error}


def test_instances_fall_in_the_bin_of_their_invisible_surface():
    rows = [_row(0.05, 0.01), _row(0.05, None), _row(0.35, 0.001), _row(1.0, float("inf"))]
    curve = occlusion_curve(rows)
    assert [c["n"] for c in curve] == [2, 0, 0, 1, 0, 0, 0, 0, 0, 1]
    assert curve[0]["accuracy"] == 50.0 and curve[3]["accuracy"] == 100.0
    assert curve[9]["accuracy"] == 0.0 and curve[9]["auc"] == 0.0  # 100% hidden: the last bin
    assert curve[1]["accuracy"] is None and curve[1]["auc"] is None
    assert 0 < curve[0]["auc"] < 100


def test_data_sets_without_the_invisible_surface_fall_back_to_the_hidden_mask():
    assert hidden_percent({"invisib_surface": -1.0, "visib_fract": 0.8}) == pytest.approx(20.0)
    assert hidden_percent({"visib_fract": 0.25}) == pytest.approx(75.0)
    assert hidden_percent({"invisib_surface": 0.4, "visib_fract": 0.9}) == pytest.approx(40.0)


def test_segmentation_iou_is_binned_by_visible_fraction():
    rows = [
        {"visib_fract": 0.95, "iou": 0.9, "iou_masks": 0.8},
        {"visib_fract": 1.0, "iou": 0.7, "iou_masks": 0.6},
        {"visib_fract": 0.15, "iou": 0.2, "iou_masks": 0.1},
    ]
    bins = by_visible_fraction(rows)
    assert len(bins) == 10
    assert bins[9]["n"] == 2 and bins[9]["iou"] == pytest.approx(0.8)
    assert bins[1]["n"] == 1 and bins[1]["iou_masks"] == pytest.approx(0.1)
    assert bins[5]["n"] == 0 and bins[5]["iou"] is None


def _evaluation(folder, method, errors):
    folder.mkdir(parents=True)
    with (folder / "instances.jsonl").open("w") as f:
        for k, e in enumerate(errors):
            f.write(json.dumps({"method": method, **_row(k / len(errors), e)}) + "\n")


def test_the_figure_draws_methods_from_several_evaluations(tmp_path):
    _evaluation(tmp_path / "a", "wposenet", [0.01] * 10)
    _evaluation(tmp_path / "b", "densefusion", list(np.linspace(0, 0.1, 10)))
    out = tmp_path / "fig"
    args = ["--runs", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(out)]
    assert occlusion.main(args + ["--methods", "densefusion", "wposenet"]) == 0
    saved = json.loads((out / "occlusion.json").read_text())
    assert list(saved["curves"]) == ["densefusion", "wposenet"]
    assert all(c["accuracy"] == 100.0 for c in saved["curves"]["wposenet"] if c["n"])
    assert (out / "occlusion.png").stat().st_size > 1000
    assert "| 0-10 (1) |" in (out / "occlusion.md").read_text()
    assert occlusion.main(args) == 2  # nothing is overwritten without --force


def test_an_unknown_method_or_a_missing_evaluation_is_named(tmp_path):
    _evaluation(tmp_path / "a", "wposenet", [0.01])
    with pytest.raises(ValueError, match="no method 'icp'.*they hold 'wposenet'"):
        choose(read_rows([tmp_path / "a"]), ["icp"])
    with pytest.raises(FileNotFoundError, match="run python -m perception.evaluate"):
        read_rows([tmp_path / "missing"])
