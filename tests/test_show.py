import json

import cv2
import numpy as np
import pytest

from scenes.export_models import main as export_main
from scenes.show import OUTPUTS
from scenes.show import main as show_main


def test_show_writes_pictures_and_ground_truth(tmp_path, capsys):
    assert show_main(["--scene", "ycb_table", "--seed", "3", "--out", str(tmp_path)]) == 0
    for name in OUTPUTS:
        assert (tmp_path / name).exists(), name
    rgb = cv2.imread(str(tmp_path / "rgb.png"))
    assert rgb.shape == (480, 640, 3) and rgb.std() > 10
    depth_mm = cv2.imread(str(tmp_path / "depth_mm.png"), cv2.IMREAD_UNCHANGED)
    assert depth_mm.dtype == np.uint16 and 600 < np.median(depth_mm) < 1500
    gt = json.loads((tmp_path / "ground_truth.json").read_text())
    assert len(gt["objects"]) == 5
    assert "005_tomato_soup_can" in capsys.readouterr().out


def test_show_never_overwrites(tmp_path, capsys):
    (tmp_path / "rgb.png").write_bytes(b"mine")
    assert show_main(["--out", str(tmp_path)]) == 2
    assert (tmp_path / "rgb.png").read_bytes() == b"mine"
    assert "--force" in capsys.readouterr().err


def test_show_reports_bad_input_without_a_traceback(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        show_main(["--scene", "kitchen", "--out", str(tmp_path)])
    assert e.value.code == 2
    assert "argument --scene: invalid choice: 'kitchen'" in capsys.readouterr().err
    assert show_main(["--models", str(tmp_path / "none"), "--out", str(tmp_path)]) == 2
    assert "does not exist" in capsys.readouterr().err


def test_exported_models_drive_a_scene(tmp_path):
    assert export_main(["--out", str(tmp_path), "--objects", "025_mug", "061_foam_brick"]) == 0
    out = tmp_path / "show"
    assert show_main(["--models", str(tmp_path), "--n-objects", "2", "--out", str(out)]) == 0
    gt = json.loads((out / "ground_truth.json").read_text())
    assert sorted(o["name"] for o in gt["objects"]) == ["025_mug", "061_foam_brick"]
