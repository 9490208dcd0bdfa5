import json

from grasp_demo import coverage as command
from grasp_demo.evaluation import coverage


def test_reasons_fall_into_three_kinds():
    assert coverage.reason_kind("no feasible grasp for this object") == "no candidate"
    assert coverage.reason_kind("no collision-free grasp (table: 3)") == "blocked"
    assert coverage.reason_kind("none of the 10 best collision-free grasps is reachable") == (
        "unreachable"
    )


def test_a_flat_box_has_a_plan_for_the_cup_only(flat_box_scene):
    name = "003_cracker_box"
    assert coverage.plannable(flat_box_scene("franka"), "franka") == {name: "blocked"}
    assert coverage.plannable(flat_box_scene("suction"), "suction") == {name: "ok"}


def test_the_report_counts_either_hand(tmp_path):
    result = coverage.CoverageResult(
        {"scenes": 2, "seed": 0, "placement": "drop", "models": None},
        outcomes={
            "franka": {"a": ["ok", "blocked"], "b": ["no candidate", "no candidate"]},
            "suction": {"a": ["blocked", "blocked"], "b": ["ok", "unreachable"]},
        },
        either={"a": [True, False], "b": [True, False]},
    )
    s = coverage.summary(result)
    assert s["franka"]["coverage"] == 0.25 and s["suction"]["coverage"] == 0.25
    assert s["either"]["coverage"] == 0.5
    assert s["franka"]["objects"]["b"]["reasons"] == {"no candidate": 2}
    md = coverage.markdown(result, s)
    assert "| b | 0% (0/2) [2/0/0] | 50% (1/2) [0/0/1] | 50% (1/2) |" in md
    coverage.plot(s, tmp_path / "coverage.png")
    assert (tmp_path / "coverage.png").stat().st_size > 1000
    json.dumps(s)  # the summary is what coverage.json holds


def test_the_command_writes_its_report(tmp_path):
    out = tmp_path / "cov"
    assert (
        command.main(["--scenes", "1", "--seed", "5", "--n-objects", "2", "--out", str(out)]) == 0
    )
    data = json.loads((out / "coverage.json").read_text())
    assert set(data["summary"]) == {"franka", "suction", "either"}
    assert data["summary"]["either"]["n"] >= 1
    assert command.main(["--scenes", "1", "--out", str(out)]) == 2  # nothing is overwritten
