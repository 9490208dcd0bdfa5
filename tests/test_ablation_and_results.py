"""The ablation's runs and the results report, end to end on a tiny rendered set."""

import json

import pytest

from perception import ablation, export_weights
from perception.data.bop import BopSplit
from perception.evaluation import results_report as results
from perception.evaluation.results_report import ReportConfig
from perception.train import config, parser
from perception.training.pose_training import train

pytestmark = pytest.mark.slow  # trains and evaluates several networks


TINY = ["--batch", "8", "--width", "0.25", "--quiet", "--eval-every", "100", "--steps", "3"]


@pytest.fixture(scope="module")
def weights(tiny_bop, tmp_path_factory):
    runs = tmp_path_factory.mktemp("runs")
    folder = tmp_path_factory.mktemp("weights")
    base = ["--data", str(tiny_bop), *TINY]
    for model in ("wposenet", "densefusion"):
        train(config(parser().parse_args([*base, "--model", model, "--out", str(runs / model)])))
        est = runs / model / "best.pt"
        ref = runs / f"{model}_ref"
        refiner = [*base, "--stage", "refiner", "--estimator", str(est), "--out", str(ref)]
        train(config(parser().parse_args(refiner)))
        ref_name = "refiner.pt" if model == "wposenet" else "densefusion_refiner.pt"
        for src, name in ((est, f"{model}.pt"), (ref / "best.pt", ref_name)):
            assert export_weights.main(["--checkpoint", str(src), "--out", str(folder / name)]) == 0
    return folder


def _most_common_objects(root, split, n):
    from collections import Counter

    counts = Counter(i.obj_id for i in BopSplit(root, split).instances)
    return [o for o, _ in counts.most_common(n)]


def test_report_has_every_table_and_reuses_finished_evaluations(tiny_bop, weights, tmp_path):
    abl = tmp_path / "ablation"
    objects = _most_common_objects(tiny_bop, "train", 3)
    code = ablation.main(
        ["--data", str(tiny_bop), "--out", str(abl), "--steps", "2", "--batch", "4"]
        + ["--parallel", "1"]
        + ["--objects", *map(str, objects)]
    )
    assert code == 0
    assert sorted(p.name for p in abl.iterdir()) == sorted(
        ["els", "con", "lrbp", "els_dcm", "con_dcm", "lrbp_dcm"]
    )
    work, out = tmp_path / "work", tmp_path / "docs"
    md = results.report(ReportConfig(tiny_bop, out, "val", work, abl, weights=weights))
    for heading in ("oracle masks", "learned masks", "sensor noise model", "the ablation"):
        assert heading in md
    for method in ("W-PoseNet + refiner", "DenseFusion + refiner", "| ICP"):
        assert method in md
    # Every Table I analogue has the verified rows and how often their confidence is right.
    assert md.count("W-PoseNet + refiner + verification") >= 3 * 2
    assert md.count("ICP + verification") >= 3 * 2
    assert md.count("flagged confident") == 3
    assert "| LRBP |" in md and "ordering" in md
    assert (out / "results" / "occlusion.png").stat().st_size > 0
    data = json.loads((out / "results" / "results.json").read_text())
    assert set(data["tables"]) == {"oracle", "learned", "noise"}
    verified = data["tables"]["oracle"]["W-PoseNet + refiner + verification"]
    assert 0 <= verified["confidence"]["confident_share"] <= 100
    assert verified["mean_over_objects"]["add_s_auc"] >= 0
    assert len(data["ablation"]) == 6
    # A second report reuses every finished evaluation instead of redoing it.
    stamps = {p: p.stat().st_mtime_ns for p in work.iterdir()}
    results.report(ReportConfig(tiny_bop, tmp_path / "again", "val", work, abl, weights=weights))
    assert {p: p.stat().st_mtime_ns for p in work.iterdir()} == stamps


def test_report_without_weights_says_how_to_make_them(tiny_bop, tmp_path):
    with pytest.raises(FileNotFoundError, match="perception.train"):
        results.report(
            ReportConfig(tiny_bop, tmp_path, "val", tmp_path / "w", weights=tmp_path / "none")
        )


def test_the_report_names_the_command_that_rendered_its_split(tmp_path):
    gen = {"frames": 200, "seed": 300, "split": "test", "models": None}
    (tmp_path / "generation_test.json").write_text(json.dumps(gen))
    line = results._rendered_by(tmp_path, "test")
    assert f"perception.generate --out {tmp_path} --split test --seed 300 --frames 200`" in line
    assert "perception.splits" in results._rendered_by(tmp_path, "val")  # no record beside it
