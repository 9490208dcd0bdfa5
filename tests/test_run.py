import json

import pytest

from grasp_demo.inspect import main as inspect_main
from grasp_demo.run import main as run_main


@pytest.mark.slow
def test_run_prints_outcomes_and_writes_a_recording(tmp_path, capsys):
    rec = tmp_path / "r.rrd"
    # The defaults: learned masks, W-PoseNet + refiner + ICP. Whether this one pick succeeds
    # is the controller's business (tests/test_episode.py); here, that the pose was found and
    # the outcome is reported.
    report = tmp_path / "r.json"
    argv = ["--seed", "3", "--target", "061_foam_brick", "--record", str(rec)]
    assert run_main([*argv, "--profile", "--json", str(report)]) == 0
    out = capsys.readouterr().out
    assert "masks learned" in out and "second look on" in out and rec.exists()
    # The profile: every phase of a verified pick, adding up to the wall time it measured.
    phases = json.loads(report.read_text())["profile"]
    for name in ("render", "segmentation", "pose network", "verification", "planning"):
        assert phases["phases"][name]["calls"] >= 1, name
    for name in ("IK (controller)", "physics", "recording", "scene build"):
        assert phases["phases"][name]["calls"] >= 1, name
    total = sum(p["seconds"] for p in phases["phases"].values())
    assert total == pytest.approx(phases["total_s"], rel=1e-6)
    assert "real-time factor" in out and "mj_step alone" in out
    row = next(line for line in out.splitlines() if line.startswith("061_foam_brick"))
    outcome, error_mm = row.split()[1], float(row.split()[2])
    assert outcome in ("success", "failed") and error_mm < 20.0
    assert run_main(["--seed", "3", "--record", str(rec)]) == 2  # never overwritten
    assert inspect_main([str(rec)]) == 0
    out = capsys.readouterr().out
    assert "/world/robot/hand" in out and "textured" in out and "layout: " in out


def test_bad_input_is_named(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        run_main(["--scene", "kitchen", "--no-record"])
    assert e.value.code == 2
    assert "argument --scene: invalid choice: 'kitchen'" in capsys.readouterr().err
    assert run_main(["--target", "999_teapot", "--no-record"]) == 2
    assert "999_teapot" in capsys.readouterr().err
    missing = tmp_path / "nowhere.pt"
    assert run_main(["--pose-source", "wposenet", "--checkpoint", str(missing), "--no-record"]) == 2
    assert "nowhere.pt does not exist" in capsys.readouterr().err


def test_the_default_recording_never_replaces_an_earlier_one(tmp_path):
    from grasp_demo.run import default_recording

    first = default_recording("ycb_table", 0, tmp_path)
    assert first == tmp_path / "ycb_table_seed0.rrd"
    first.write_bytes(b"earlier")
    second = default_recording("ycb_table", 0, tmp_path)
    assert second == tmp_path / "ycb_table_seed0_2.rrd"
    second.write_bytes(b"earlier too")
    assert default_recording("ycb_table", 0, tmp_path).name == "ycb_table_seed0_3.rrd"


def test_inspect_refuses_a_file_that_is_not_a_recording(tmp_path, capsys):
    path = tmp_path / "notes.rrd"
    path.write_text("not a recording\n")
    assert inspect_main([str(path)]) == 2
    err = capsys.readouterr().err
    assert "cannot read" in err and "Traceback" not in err
