"""Evaluations side by side: each report's rows, named, with their clearance and interval."""

import json

import pytest

from grasp_demo.compare import main


def _report(folder, hand, rates):
    folder.mkdir(parents=True)
    results = {
        source: {
            "episodes": 10,
            "overall": {
                "clearance": {"n": 50, "successes": int(50 * r), "rate": r, "ci95": [r - 0.1, r]},
                "per_attempt": {"n": 60, "successes": int(50 * r), "rate": r * 0.9},
            },
        }
        for source, r in rates.items()
    }
    config = {"placement": "pile", "hand": hand}
    (folder / "grasp_results.json").write_text(
        json.dumps({"results": results, "episodes": [{"config": config}]})
    )


def test_two_evaluations_side_by_side(tmp_path, capsys):
    _report(tmp_path / "a", "franka", {"oracle": 0.5, "wposenet+verify": 0.4})
    _report(tmp_path / "b", "franka+suction", {"oracle": 0.9})
    out = tmp_path / "cmp"
    assert (
        main([f"alone={tmp_path / 'a'}", f"tool change={tmp_path / 'b'}", "--out", str(out)]) == 0
    )
    md = (out / "comparison.md").read_text()
    assert "| alone | pile | franka | wposenet+verify | 10 | 40.0% [30.0, 40.0] | 36.0% |" in md
    assert "| tool change | pile | franka+suction | oracle | 10 | 90.0%" in md
    assert (out / "comparison.png").stat().st_size > 0
    rows = json.loads((out / "comparison.json").read_text())["rows"]
    assert [r["evaluation"] for r in rows] == ["alone", "alone", "tool change"]
    assert main([f"again={tmp_path / 'a'}", "--out", str(out)]) == 2  # never overwritten


def test_a_folder_without_a_report_is_named(tmp_path, capsys):
    assert main([f"x={tmp_path}", "--out", str(tmp_path / "cmp")]) == 2
    assert "no grasp_results.json in" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["no-equals-sign", "--out", str(tmp_path / "cmp")])
