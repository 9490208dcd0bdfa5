"""Data generation on Ray: frames rendered by Ray tasks and written by the driver are the same
bytes as the local path's, and a cluster that cannot be used is refused before anything runs."""

from __future__ import annotations

from pathlib import Path

import pytest

from perception import generate


def _files(root: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()
    }


@pytest.mark.slow
def test_frames_rendered_on_ray_are_the_bytes_of_the_local_generation(tmp_path):
    pytest.importorskip("ray")
    common = ["--frames", "3", "--seed", "5", "--split", "val"]
    assert generate.main([*common, "--out", str(tmp_path / "local"), "--workers", "1"]) == 0
    assert generate.main([*common, "--out", str(tmp_path / "ray"), "--ray", "--workers", "2"]) == 0
    local, on_ray = _files(tmp_path / "local"), _files(tmp_path / "ray")
    assert len([n for n in local if n.endswith(".png")]) > 6  # rgb, depth and masks of 3 frames
    assert local.keys() == on_ray.keys()
    assert [n for n in local if local[n] != on_ray[n]] == []


def test_an_unreachable_cluster_is_refused_before_anything_runs(tmp_path, capsys, closed_port):
    pytest.importorskip("ray")
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        generate.main(["--frames", "2", "--out", str(out), "--ray", f"127.0.0.1:{closed_port}"])
    assert e.value.code == 2 and "no Ray cluster answers" in capsys.readouterr().err
    assert not out.exists()
