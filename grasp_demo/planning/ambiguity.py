"""Grasps that hold whichever pose is right: when verification leaves several pose hypotheses
in the running (an ambiguous pose), keep the candidates that are also grasps of the object at
every other hypothesis (a side grasp of a can does not care how the can is turned about its
axis), so that the plan does not depend on which hypothesis is true."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from grasp_demo.planning.grasps import GraspSet
from scenes.profiling import timed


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


@timed("planning: rival poses")
def robust(
    grasps: GraspSet,
    pose: np.ndarray,
    others: list[np.ndarray],
    cfg: AmbiguityConfig,
    axisymmetric: bool = False,
    among: np.ndarray | None = None,
) -> np.ndarray:
    """(K,) whether candidate k, planned at `pose`, is also a candidate of the object at each
    pose in `others` (the same TCP pose in the world, seen from that pose's object frame); for
    an axisymmetric hand (the cup) the turn about the approach does not matter. Where `among`
    (K,) is given only the candidates it marks are tested (the others come back False): the
    planner asks about those that passed its cheaper tests, a fraction of a heap's thousands."""
    keep = np.ones(len(grasps), bool) if among is None else np.asarray(among, bool).copy()
    if not others or not keep.any():
        return keep
    # Neighbours in position and in the approach and closing axes at once (the axes scaled so
    # that the angle's chord weighs as the distance does): a superset of the matches, which
    # are then checked exactly; by position alone a can's thousands of candidates within a
    # centimetre of each other would all be compared.
    scale = cfg.position / (2 * np.sin(np.radians(cfg.angle_deg) / 2))

    def key(T: np.ndarray, flip: float = 1.0) -> np.ndarray:
        axes = [T[:, :3, 3], scale * T[:, :3, 2]]
        return np.concatenate(axes if axisymmetric else axes + [flip * scale * T[:, :3, 1]], 1)

    tree = cKDTree(key(grasps.poses))
    radius = cfg.position * np.sqrt(2 if axisymmetric else 3)
    world = pose[None] @ grasps.poses
    for other in others:
        k = np.flatnonzero(keep)
        local = np.linalg.inv(other)[None] @ world[k]  # the grasps in that pose's object frame
        held = np.zeros(len(k), bool)
        for flip in (1.0,) if axisymmetric else (1.0, -1.0):  # closing either way
            _held_by_neighbours(
                grasps, tree, key(local, flip), local, held, radius, cfg, axisymmetric
            )
        keep[k] = held
    return keep


def _held_by_neighbours(
    grasps: GraspSet,
    tree: cKDTree,
    q: np.ndarray,
    local: np.ndarray,
    held: np.ndarray,
    radius: float,
    cfg: AmbiguityConfig,
    axisymmetric: bool,
    nearest: int = 4,
) -> None:
    """Mark in `held` the grasps `local` (keys `q`) not yet held that match a candidate within
    `radius` of their key: the `nearest` few first, every neighbour only where those were all
    inside the radius and none matched (most grasps match one of their nearest few, and
    listing every neighbour of thousands costs several times the search)."""
    todo = np.flatnonzero(~held)
    _, near = tree.query(q[todo], k=nearest, distance_upper_bound=radius)
    for column in near.T:
        found = (column < len(grasps)) & ~held[todo]
        match = _matches(grasps, local[todo[found]], column[found], cfg, axisymmetric)
        held[todo[found]] |= match
    rest = todo[~held[todo] & (near[:, -1] < len(grasps))]
    if not len(rest):
        return
    ball = tree.query_ball_point(q[rest], radius)
    counts = np.fromiter((len(n) for n in ball), int, len(ball))
    if not counts.sum():
        return
    row = np.repeat(rest, counts)  # a (grasp, neighbour) pair each
    j = np.concatenate([np.asarray(n, int) for n in ball])
    held[row[_matches(grasps, local[row], j, cfg, axisymmetric)]] = True


def _matches(
    grasps: GraspSet, local: np.ndarray, j: np.ndarray, cfg: AmbiguityConfig, axisymmetric: bool
) -> np.ndarray:
    """(n,) whether candidate j[i] is the grasp local[i] (4x4, object frame) within the
    position and angle tolerances; the closing axis either way round."""
    cos = np.cos(np.radians(cfg.angle_deg))
    ok = np.linalg.norm(grasps.poses[j, :3, 3] - local[:, :3, 3], axis=1) <= cfg.position
    ok &= np.einsum("ni,ni->n", grasps.poses[j, :3, 2], local[:, :3, 2]) >= cos
    if not axisymmetric:
        ok &= np.abs(np.einsum("ni,ni->n", grasps.poses[j, :3, 1], local[:, :3, 1])) >= cos
    return ok
