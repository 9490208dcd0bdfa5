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
    for name in evaluate.OUTPUTS:
        assert (out / name).stat().st_size > 0
    assert evaluate.main(["--data", str(tiny_bop), "--split", "val", "--out", str(out)]) == 2
