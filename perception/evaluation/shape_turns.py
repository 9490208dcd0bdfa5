"""The turns of each evaluated object's shape (its near-symmetries, found from its model), for
the rotation error up to them (`metrics.rotation_error_up_to_turns_deg`): how much of a pose's
rotation error the shape alone could have told, and how much only the texture can.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from perception.verification.symmetries import SymmetryConfig, near_symmetries

DENSE = 20  # times as many points in the surface the probes are measured against

TURNS = SymmetryConfig()  # verification's own settings


def shape_turns(
    root: Path, obj_id: int, probes: np.ndarray, cfg: SymmetryConfig = TURNS
) -> list[np.ndarray]:
    """3x3 rotations, other than the identity, that map the surface of model `obj_id` of the
    BOP data set at `root` onto itself (`near_symmetries`: `probes`, samples of that surface
    such as the evaluation's model points, turned and found within `cfg.tolerance` of it)."""
    path = Path(root) / "models" / f"obj_{obj_id:06d}.ply"
    if not path.exists():
        raise FileNotFoundError(f"{path} is missing: not a model of the BOP data set at {root}")
    mesh = trimesh.load(path, process=False, force="mesh")
    mesh = trimesh.Trimesh(np.asarray(mesh.vertices) / 1000.0, mesh.faces, process=False)
    dense, _ = trimesh.sample.sample_surface(mesh, DENSE * len(probes), seed=obj_id + 1)
    return [T[:3, :3] for T in near_symmetries(np.asarray(probes), np.asarray(dense), cfg)]


def settings_text(cfg: SymmetryConfig = TURNS) -> str:
    """The turns' tolerance in words, for the reports."""
    return (
        f"turns about its principal axes that land its surface within "
        f"{1000 * cfg.tolerance:.0f} mm at {100 * cfg.quantile:.0f}% of its points"
    )
