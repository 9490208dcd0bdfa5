"""Where verification's textured models come from: a scene's object set (the embedded objects or
a YCB-Video-layout folder, `--models DIR`) or a BOP dataset's `models/` (PLY with texture
coordinates and a PNG, as BOP's YCB-V, or with vertex colours)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from perception.verification.appearance import TexturedModel


def textured(model) -> TexturedModel:
    """The verification model of a `scenes` ObjectModel (samples seeded by its id)."""
    return TexturedModel.from_mesh(
        model.name, model.trimesh(), seed=model.info.id, symmetric=model.info.symmetric
    )


class _OnFirstUse(dict):
    """name -> TexturedModel, each made when first asked for (building all 21 costs seconds)."""

    def __init__(self, objects, names: list[str]):
        super().__init__()
        self.objects, self.names = objects, set(names)

    def __contains__(self, name) -> bool:
        return name in self.names

    def __missing__(self, name: str) -> TexturedModel:
        if name not in self.names:
            raise KeyError(name)
        self[name] = textured(self.objects.get(name))
        return self[name]


def from_object_set(models: Path | None = None, names: list[str] | None = None) -> dict:
    """name -> TexturedModel of the embedded objects, or of a YCB-Video-layout folder (made on
    first use)."""
    from scenes import ObjectSet

    objects = ObjectSet.load(models)
    return _OnFirstUse(objects, list(names or objects.names))


def from_bop(root: Path) -> dict[int, TexturedModel]:
    """obj_id -> TexturedModel of ROOT/models (millimetres, as BOP stores them)."""
    from perception.data.bop import read_models

    info = read_models(root, n_points=8)
    out = {}
    for obj_id, m in info.items():
        mesh = trimesh.load(
            Path(root) / "models" / f"obj_{obj_id:06d}.ply", process=False, force="mesh"
        )
        mesh.vertices = np.asarray(mesh.vertices, dtype=np.float64) / 1000.0
        out[obj_id] = TexturedModel.from_mesh(m.name, mesh, seed=obj_id, symmetric=m.symmetric)
    return out
