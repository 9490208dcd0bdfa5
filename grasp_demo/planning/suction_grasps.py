"""Suction points for the vacuum cup, computed from an object's model in its own frame.

A candidate is the cup's tool-centre-point pose in the object frame: its origin on the surface,
z along the inward normal (the approach), x and y arbitrary (the cup is round; the planner turns
it about z to suit the arm). A point qualifies where the surface is flat enough for the cup's
rim: a ring of the rim's radius around it, in the tangent plane, lies on the surface within
what the bellows' lip reaches (so a can's side qualifies, a box's edge does not), with normals
close to the centre's, on the mesh and on the convex parts that MuJoCo
collides with alike. Candidates are scored by how far the centre of
mass lies off the cup's axis (a load far off the axis peels the cup). Cached on disk by the
model's content, as the Franka hand's grasps are.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from grasp_demo.planning.grasps import GraspSet, memoised
from scenes.objects.model import ObjectModel
from scenes.profiling import timed
from scenes.robot.suction_cup import DEFAULT as CUP

VERSION = 3  # part of the cache key: bump when the sampling or the checks change


@dataclass(frozen=True)
class SuctionConfig:
    centres: int = 1500  # candidate centres sampled on the surface
    dense_samples: int = 30000  # the surface the rim is checked against
    rim_radius: float = CUP.rim_radius + CUP.sphere_radius  # where the lip touches, metres
    rim_points: int = 16
    # Every rim point this close to the surface: the lip's reach, less room for the pose's error.
    flatness: float = CUP.lip_reach - 0.0015
    normal_deg: float = 30.0  # and the surface's normal there this close to the centre's
    keep: int = 1500
    approach_clearance: float = 0.10  # the pre-grasp stands this far back along the approach
    seed: int = 0


def cup_collides(points_tcp: np.ndarray, clearance: float, margin: float = 0.0) -> np.ndarray:
    """Whether the tool (the cup and its shaft back to the flange), swept in from `clearance`
    back along the approach, would pass within `margin` of any of `points_tcp` (..., N, 3) in
    TCP frames; the surface under the cup's face (z about 0) is where it should touch, so a
    margin of 4 mm or more makes the face itself collide (what an obstacle must not be under)."""
    radial = np.linalg.norm(points_tcp[..., :2], axis=-1)
    z = points_tcp[..., 2]
    tool = (
        (radial < CUP.shaft_radius + 0.003 + margin)
        & (z < -0.004 + margin)
        & (z > -CUP.length - clearance)
    )
    return tool.any(axis=-1)


def _tangent_frames(normals: np.ndarray) -> np.ndarray:
    """(N, 3, 3) rotations whose z column is -normal (the approach into the surface)."""
    z = -normals
    helper = np.where(np.abs(z[:, :1]) < 0.9, [[1.0, 0, 0]], [[0, 1.0, 0]])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=2)


class _Surface:
    """Dense samples of a surface with their normals, for point-to-plane distances."""

    def __init__(self, mesh: trimesh.Trimesh, samples: int, seed: int):
        self.points, face = trimesh.sample.sample_surface(mesh, samples, seed=seed)
        self.normals = mesh.face_normals[face]
        self.tree = cKDTree(self.points)

    def near(self, query: np.ndarray, tolerance: float, normal: np.ndarray, cos: float):
        """(...,) whether each query point (..., 3) lies within `tolerance` of the surface's
        tangent plane at the nearest sample (itself within a few tolerances: the surface is
        there), with that sample's normal within acos(cos) of `normal` (..., 3)."""
        gap, k = self.tree.query(query.reshape(-1, 3))
        gap, k = gap.reshape(query.shape[:-1]), k.reshape(query.shape[:-1])
        off_plane = np.abs(np.einsum("...j,...j->...", query - self.points[k], self.normals[k]))
        agree = np.einsum("...j,...j->...", self.normals[k], normal)
        return (gap < 4 * tolerance) & (off_plane < tolerance) & (agree > cos)


@timed("grasp candidates")
def compute_suction_grasps(model: ObjectModel, cfg: SuctionConfig = SuctionConfig()) -> GraspSet:
    mesh = trimesh.Trimesh(model.vertices, model.faces, process=False)
    # The physics collides with the convex parts, not with the mesh: the rim must lie on both.
    hulls = trimesh.util.concatenate([trimesh.convex.convex_hull(c) for c in model.collision])
    surfaces = [_Surface(m, cfg.dense_samples, cfg.seed + i) for i, m in enumerate((mesh, hulls))]
    centres, face = trimesh.sample.sample_surface(mesh, cfg.centres, seed=cfg.seed + 2)
    normals = mesh.face_normals[face]
    frames = _tangent_frames(normals)
    phi = np.linspace(0, 2 * np.pi, cfg.rim_points, endpoint=False)
    ring = cfg.rim_radius * np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
    rim = centres[:, None] + np.einsum("nij,kj->nki", frames, ring)  # (N, K, 3)
    rim = np.concatenate([rim, centres[:, None]], axis=1)
    cos = np.cos(np.radians(cfg.normal_deg))
    flat = np.ones(len(centres), bool)
    for surface in surfaces:
        flat &= surface.near(rim, cfg.flatness, normals[:, None], cos).all(1)
    if not flat.any():
        return GraspSet(np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0))
    com = model.mass_properties.com
    off_axis = np.linalg.norm(np.cross(com - centres, frames[:, :, 2]), axis=1)
    scores = np.exp(-off_axis / 0.05)
    check = model.points[:: max(1, len(model.points) // 1200)]
    keep = np.flatnonzero(flat)
    local = np.einsum("kji,knj->kni", frames[keep], check[None] - centres[keep, None])
    keep = keep[~cup_collides(local, cfg.approach_clearance)]
    keep = keep[np.argsort(scores[keep])[::-1][: cfg.keep]]
    poses = np.tile(np.eye(4), (len(keep), 1, 1))
    poses[:, :3, :3], poses[:, :3, 3] = frames[keep], centres[keep]
    return GraspSet(poses, np.zeros(len(keep)), scores[keep])


def cached_suction_grasps(
    model: ObjectModel, cfg: SuctionConfig = SuctionConfig(), cache: Path | None = None
) -> GraspSet:
    """`compute_suction_grasps`, memoised on disk by the model's geometry and the configuration."""
    key = repr(("suction", VERSION, sorted(asdict(cfg).items())))
    return memoised(model, key, lambda: compute_suction_grasps(model, cfg), cache)
