"""What the depth image shows over the table that no detection explains: an obstacle the
planner must keep the hand from, though it cannot name it (a neighbour the masks missed).

In a heap the segmentation network misses some objects, or parts of them. A planner that knew
only the detections' models would send the fingers through what it did not detect, and the
arm would stall on it on the way in. So the points over the table that no mask claims, and
that no posed model (the target's or a neighbour's) lies near, are an obstacle of their own,
as a grasp planner that checks collisions against the scene's whole point cloud treats them.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from scenes.frame import Frame


@dataclass(frozen=True)
class UnexplainedConfig:
    # metres over the table top: lower points are the table (its depth noise is ~2 mm at 1 m)
    min_height: float = 0.015
    # metres from the robot's base axis (x = y = 0): the fixed camera sees the base there, and
    # no object the arm can pick stands so near it
    base_radius: float = 0.15
    # metres: a point this near a posed model is that object's (an edge its mask left out)
    explained_distance: float = 0.01
    voxel: float = 0.005  # metres: the points kept, one per voxel


def over_table(
    points_world: np.ndarray,
    table_z: float,
    table_x: tuple[float, float],
    table_y: tuple[float, float],
    config: UnexplainedConfig = UnexplainedConfig(),
) -> np.ndarray:
    """(N,) which world points stand over the table: above its top by `min_height`, inside its
    extent, and away from the robot's base."""
    x, y, z = points_world[:, 0], points_world[:, 1], points_world[:, 2]
    return (
        (z > table_z + config.min_height)
        & (x > table_x[0])
        & (x < table_x[1])
        & (y > table_y[0])
        & (y < table_y[1])
        & (np.hypot(x, y) > config.base_radius)
    )


def voxel_downsample(points: np.ndarray, voxel: float) -> np.ndarray:
    """One point per occupied voxel of side `voxel` (the first in the input's order): a dense
    patch of a few thousand pixels becomes the few hundred points a collision check needs."""
    if len(points) == 0:
        return points.reshape(0, 3)
    cells = np.floor(points / voxel).astype(np.int64)
    _, first = np.unique(cells, axis=0, return_index=True)
    return points[np.sort(first)]


def unexplained_points(
    candidates: np.ndarray,
    models_world: list[np.ndarray],
    config: UnexplainedConfig = UnexplainedConfig(),
) -> np.ndarray:
    """(M, 3) the points of `candidates` (N, 3, world; those over the table that no mask
    claims) farther than `explained_distance` from every posed model's points (each (K, 3),
    world), one per `voxel`."""
    pts = voxel_downsample(np.asarray(candidates, float).reshape(-1, 3), config.voxel)
    models = [m for m in models_world if len(m)]
    if len(pts) == 0 or not models:
        return pts
    d, _ = cKDTree(np.vstack(models)).query(pts, distance_upper_bound=config.explained_distance)
    return pts[~np.isfinite(d)]


def posed_neighbour(
    seen: np.ndarray,
    model_world: np.ndarray,
    target_world: np.ndarray | None = None,
    config: UnexplainedConfig = UnexplainedConfig(),
) -> np.ndarray:
    """(K + M, 3) a posed neighbour as an obstacle: its model where its estimate puts it
    (`model_world`, (K, 3)), and the points the camera saw of it (`seen`, (N, 3)) that neither
    that model nor the target's (`target_world`) lies near, one per voxel. A neighbour whose
    pose is off is still where the camera saw it: the fingers meet the real object. Seen points
    near the target's estimate are left out, because they are the target's (a mask that bled
    over)."""
    explained = [model_world] if target_world is None else [model_world, target_world]
    return np.vstack([model_world, unexplained_points(seen, explained, config)])


def in_frame(
    frame: Frame,
    masks: Iterable[np.ndarray],
    models_world: list[np.ndarray],
    table_z: float,
    table_x: tuple[float, float],
    table_y: tuple[float, float],
    config: UnexplainedConfig = UnexplainedConfig(),
) -> np.ndarray:
    """(M, 3) world points of `frame` over the table that none of `masks` ((H, W) bool, every
    detection's) claims and no posed model (each (K, 3), world) lies near, one per voxel."""
    claimed = np.zeros(frame.depth.shape, bool)
    for mask in masks:
        claimed |= mask
    keep = ~claimed & np.isfinite(frame.depth) & (frame.depth > 0)
    c2w = frame.camera_to_world
    pts = frame.intrinsics.backproject(frame.depth)[keep] @ c2w[:3, :3].T + c2w[:3, 3]
    pts = pts[over_table(pts, table_z, table_x, table_y, config)]
    return unexplained_points(pts, models_world, config)
