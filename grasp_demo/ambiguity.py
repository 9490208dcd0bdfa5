"""Grasps that hold whichever pose is right: when verification leaves several pose hypotheses
in the running (an ambiguous pose), keep the candidates that are also grasps of the object at
every other hypothesis (a side grasp of a can does not care how the can is turned about its
axis), so that the plan does not depend on which hypothesis is true."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from grasp_demo.grasps import GraspSet


@dataclass(frozen=True)
class AmbiguityConfig:
    running: float = 0.3  # hypotheses within this of the best score are still in the running
    distinct: float = 0.02  # metres (mean model-point distance) for a hypothesis to be another pose
    position: float = 0.01  # metres: a grasp at another pose matches a candidate this close,
    angle_deg: float = 20.0  # with its approach and closing axes this close


def rivals(
    verification, camera_to_world: np.ndarray, points: np.ndarray, cfg: AmbiguityConfig
) -> list[np.ndarray]:
    """The world poses (4x4) of the hypotheses still in the running that are other poses than
    the chosen one (by the mean distance of the model's points between the two)."""
    chosen = verification.R @ points.T
    out = []
    for h in verification.hypotheses:
        if h.score.total < verification.score - cfg.running:
            continue
        moved = h.R @ points.T + (h.t - verification.t)[:, None]
        if np.linalg.norm(moved - chosen, axis=0).mean() <= cfg.distinct:
            continue  # the same pose, or a twin of it that moves no model point
        T = np.eye(4)
        T[:3, :3], T[:3, 3] = h.R, h.t
        out.append(camera_to_world @ T)
    return out


def robust(
    grasps: GraspSet,
    pose: np.ndarray,
    others: list[np.ndarray],
    cfg: AmbiguityConfig,
    axisymmetric: bool = False,
) -> np.ndarray:
    """(K,) whether candidate k, planned at `pose`, is also a candidate of the object at each
    pose in `others` (the same TCP pose in the world, seen from that pose's object frame); for
    an axisymmetric hand (the cup) the turn about the approach does not matter."""
    keep = np.ones(len(grasps), bool)
    if not others or not len(grasps):
        return keep
    tree = cKDTree(grasps.poses[:, :3, 3])
    cos = np.cos(np.radians(cfg.angle_deg))
    world = pose[None] @ grasps.poses
    for other in others:
        local = np.linalg.inv(other)[None] @ world  # the grasps in that pose's object frame
        near = tree.query_ball_point(local[:, :3, 3], cfg.position)
        for k in np.flatnonzero(keep):
            j = np.asarray(near[k], int)
            if not len(j):
                keep[k] = False
                continue
            approach = grasps.poses[j, :3, 2] @ local[k, :3, 2] >= cos
            if axisymmetric:
                keep[k] = bool(approach.any())
                continue
            closing = np.abs(grasps.poses[j, :3, 1] @ local[k, :3, 1]) >= cos  # either way
            keep[k] = bool((approach & closing).any())
    return keep
