"""The evaluation command, run with the shipped weights on a tiny rendered split."""

import json

import pytest

from perception import evaluate

pytestmark = pytest.mark.slow


def test_evaluate_defaults_to_the_shipped_weights_and_keeps_earlier_results(tiny_bop, tmp_path):
    out = tmp_path / "eval"
    assert evaluate.main(["--data", str(tiny_bop), "--split", "val", "--out", str(out)]) == 0
    summary = json.loads((out / "results.json").read_text())
    assert set(summary["methods"]) == {"wposenet", "wposenet + refiner x2"}
    overall = summary["methods"]["wposenet"]["all_instances"]
    # The shipped network scores 92 on these frames and 91 on the test split.
    assert overall["n"] >= 5 and overall["adds_auc"] > 80
    from perception.evaluation.pose_evaluation import OUTPUTS

    for name in OUTPUTS:
        assert (out / name).stat().st_size > 0
    assert evaluate.main(["--data", str(tiny_bop), "--split", "val", "--out", str(out)]) == 2


def test_every_instance_is_written_for_analysis(tiny_bop, tmp_path):
    out = tmp_path / "eval"
    assert evaluate.main(["--data", str(tiny_bop), "--split", "val", "--out", str(out)]) == 0
    rows = [json.loads(line) for line in (out / "instances.jsonl").read_text().splitlines()]
    summary = json.loads((out / "results.json").read_text())
    n = summary["methods"]["wposenet"]["all_instances"]["n"]
    assert sum(r["method"] == "wposenet" for r in rows) == n
    assert all({"obj_id", "add_s", "re", "visib_fract"} <= set(r) for r in rows)
    # Forgiving the shape's turns never adds error, and the tiny set's cans and boxes have some.
    assert all(r["re_shape"] <= r["re"] + 1e-9 for r in rows)
    assert any(n > 0 for n in summary["shape_turns"].values())


def test_an_unknown_verifier_setting_is_refused_before_anything_runs(tiny_bop, tmp_path, capsys):
    args = ["--data", str(tiny_bop), "--split", "val", "--verify", "--out", str(tmp_path / "e")]
    assert evaluate.main([*args, "--verifier", "twin=48"]) == 2
    err = capsys.readouterr().err
    assert "unknown verifier setting 'twin'" in err and "twins" in err
    assert evaluate.main([*args, "--verifier", "twins=many"]) == 2
    assert "twins='many': expected int" in capsys.readouterr().err
    assert not (tmp_path / "e").exists()
    with pytest.raises(SystemExit) as stop:  # argparse's own usage error
        evaluate.main([*args, "--verifier", "twins"])
    assert stop.value.code == 2 and "expected FIELD=VALUE" in capsys.readouterr().err
