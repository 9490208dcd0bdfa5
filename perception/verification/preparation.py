"""What verification prepares for each model before its first frame: its near-symmetries and
the nearest-point look-up table that polishing matches against. Both are pure functions of the
model's samples and the settings, so they are kept on disk by that content
(`scenes.disk_cache`): a model is prepared once per machine, not once per process.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from perception.geometry.nearest import NearestGrid
from perception.verification.appearance import TexturedModel
from perception.verification.symmetries import SymmetryConfig, near_symmetries
from scenes import disk_cache

VERSION = 1  # raise when what is kept, or how it is computed, changes


@dataclass(frozen=True)
class Prepared:
    symmetries: list[np.ndarray]  # 4x4 model-frame transforms (`near_symmetries`)
    grid: NearestGrid  # nearest model point by look-up, cells of `grid` metres


def prepare(model: TexturedModel, symmetry: SymmetryConfig, grid: float) -> Prepared:
    """The model's near-symmetries and look-up table, from the disk cache or computed (and
    kept there)."""
    settings = repr((VERSION, sorted(asdict(symmetry).items()), grid))
    key = disk_cache.content_key([model.points, model.surface], settings)
    path = disk_cache.cache_root() / "verification" / f"{model.name}_{key}.npz"

    def compute() -> dict[str, np.ndarray]:
        found = near_symmetries(model.points, model.surface, symmetry)
        table = NearestGrid(model.points, grid).table
        return {"symmetries": np.array(found).reshape(-1, 4, 4), "table": table}

    kept = disk_cache.memoised(path, compute)
    return Prepared(list(kept["symmetries"]), NearestGrid(model.points, grid, table=kept["table"]))
