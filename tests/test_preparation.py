"""Verification's per-model preparation is kept on disk by the model's content: read back, it is
what computing it gives, and another model or setting is another entry."""

from __future__ import annotations

import numpy as np

from perception.geometry.nearest import NearestGrid
from perception.verification.appearance import TexturedModel
from perception.verification.preparation import prepare
from perception.verification.symmetries import SymmetryConfig, near_symmetries
from scenes import ObjectSet


def _textured(name: str) -> TexturedModel:
    m = ObjectSet.embedded().get(name)
    return TexturedModel.from_mesh(name, m.trimesh(), seed=m.info.id, symmetric=m.info.symmetric)


def test_kept_preparation_is_what_computing_it_gives(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    box = _textured("003_cracker_box")
    first = prepare(box, SymmetryConfig(), 0.004)
    kept = list((tmp_path / "wposenet-grasp" / "verification").glob("003_cracker_box_*.npz"))
    assert len(kept) == 1
    again = prepare(box, SymmetryConfig(), 0.004)  # read back from the file
    direct = near_symmetries(box.points, box.surface, SymmetryConfig())
    assert len(direct) == len(again.symmetries) >= 3  # a box: its three half turns at least
    assert all(np.array_equal(a, b) for a, b in zip(direct, again.symmetries, strict=True))
    assert np.array_equal(again.grid.table, NearestGrid(box.points, 0.004).table)
    q = box.points[:50] + 0.002
    assert np.array_equal(first.grid.query(q)[1], again.grid.query(q)[1])
    # Another setting or another model is another entry, never a stale one.
    prepare(box, SymmetryConfig(step_deg=30.0), 0.004)
    prepare(_textured("025_mug"), SymmetryConfig(), 0.004)
    assert len(list((tmp_path / "wposenet-grasp" / "verification").glob("*.npz"))) == 3
