"""An object's geometric near-symmetries, found from its model: the rotations about its principal
axes (through the centroid) that map its surface onto itself within a few millimetres. A box
has the half turns; a can's axis has every step, so the pose about it must come from the image.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class SymmetryConfig:
    step_deg: float = 15.0  # rotations tried: multiples of this about each principal axis
    # metres: how far the turned surface may lie from the surface at the `quantile` of its
    # points (not all of them, so that a mug's handle or a bottle's cap, a small part of the
    # surface, do not hide the body's axis; not the median, which a box turned in the plane
    # of its largest faces would pass)
    tolerance: float = 0.003
    quantile: float = 0.8
    probes: int = 800  # surface points turned and measured


def principal_axes(points: np.ndarray) -> np.ndarray:
    """(3, 3) the unit principal axes of `points` as rows, largest spread first, right-handed
    (a proper rotation: eigenvectors come with arbitrary signs, and a frame built from a
    left-handed triple would turn an orientation into its mirror image)."""
    centred = points - points.mean(axis=0)
    _, vecs = np.linalg.eigh(centred.T @ centred)
    axes = vecs[:, ::-1].T
    if np.linalg.det(axes) < 0:
        axes[2] *= -1
    return axes


def near_symmetries(
    points: np.ndarray, dense: np.ndarray, cfg: SymmetryConfig = SymmetryConfig()
) -> list[np.ndarray]:
    """4x4 model-frame transforms x -> S (x - c) + c, other than the identity, under which the
    surface sampled by `points` lands within `cfg.tolerance` (at `cfg.quantile`) of the dense
    surface sample `dense`."""
    c = dense.mean(axis=0)
    tree = cKDTree(dense)
    rng = np.random.default_rng(0)
    probes = points[rng.permutation(len(points))[: cfg.probes]] - c
    steps = np.arange(1, int(round(360.0 / cfg.step_deg)))
    turns = [
        Rotation.from_rotvec(np.radians(k * cfg.step_deg) * axis).as_matrix()
        for axis in principal_axes(dense)
        for k in steps
    ]
    # Every turned probe in one tree query (each point's nearest is its own, whatever the
    # batch): the same distances as a query per turn, at a fraction of the calls.
    d, _ = tree.query(np.concatenate([probes @ S.T + c for S in turns]), workers=-1)
    spread = np.quantile(d.reshape(len(turns), -1), cfg.quantile, axis=1)
    found: list[np.ndarray] = []
    for S, q in zip(turns, spread, strict=True):
        if q < cfg.tolerance and not any(_same(S, F[:3, :3]) for F in found):
            T = np.eye(4)
            T[:3, :3], T[:3, 3] = S, c - S @ c
            found.append(T)
    return found


def _same(A: np.ndarray, B: np.ndarray, tol_deg: float = 1.0) -> bool:
    cos = (np.trace(A @ B.T) - 1) / 2
    return bool(np.degrees(np.arccos(np.clip(cos, -1, 1))) < tol_deg)
