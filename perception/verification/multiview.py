"""Verification against several views at once: pose hypotheses in the world frame, each scored
in every camera that saw the object (its depth, mask and colour in that camera's own frame),
the scores averaged; a pose is confident above the one view's margin over the square root of the
number of views (`mean_margin`: the mean of n independent views' scores is that much less noisy,
and the one view's margin was chosen on single views).

A pose that one view cannot tell from its rivals (a mug whose handle is hidden, a bowl turned
about its axis) is often plain from another: the hypotheses of every view are pooled, polished
on all the views' points together, each is scored in all of them, and the best total wins;
its margin is to the best total of a pose more than `distinct` away, as for one view.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from perception.verification.score import Observation, score_many
from perception.verification.verifier import Hypothesis, ModelVerifier, Verification


@dataclass(frozen=True)
class View:
    """What one camera saw of the object, and where the camera was (4x4 camera-to-world)."""

    observation: Observation
    camera_to_world: np.ndarray


def _in_camera(T_world: np.ndarray, world_to_camera: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    T = world_to_camera @ T_world
    return T[:3, :3], T[:3, 3]


def mean_margin(one_view: float, views: int) -> float:
    """The margin of a mean score over `views` views that is as safe as `one_view` is for one:
    each view's score errs independently of the others' (its own noise, occlusion, texture),
    so their mean errs sqrt(views) times less. On the validation seeds (5000-5239, docs/
    grasping.md) the poses it flags confident after a look were within 2 cm as often as those
    above the one view's margin (98.8%), and half as many again were flagged."""
    if views < 1:
        raise ValueError(f"a margin needs at least one view, got {views}")
    return one_view / math.sqrt(views)


def world_pose(R: np.ndarray, t: np.ndarray, camera_to_world: np.ndarray) -> np.ndarray:
    """The 4x4 model-to-world pose of a model-to-camera (R, t)."""
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return camera_to_world @ T


def _polished_together(
    verifier: ModelVerifier, views: list[View], poses: list[np.ndarray]
) -> list[np.ndarray]:
    """`poses` (4x4 model-to-world) polished by ICP on the points of every view that saw the
    object at once, in the world frame: a pose that each view alone leaves a little off (a
    pitcher's handle seen by one, its body by the other) can fit them all. None with fewer
    than two such views."""
    cfg, rng = verifier.cfg, np.random.default_rng(0)
    clouds = []
    for view in views:
        points = view.observation.points
        if len(points) >= 6:
            sub = points[rng.permutation(len(points))[: cfg.screen_points]]
            clouds.append(sub @ view.camera_to_world[:3, :3].T + view.camera_to_world[:3, 3])
    if len(clouds) < 2 or not poses:
        return []
    T = np.stack(poses)
    Rs, ts, _ = verifier.fast.refine_many(
        np.concatenate(clouds), T[:, :3, :3], T[:, :3, 3], cfg.polish_iterations
    )
    out = np.tile(np.eye(4), (len(T), 1, 1))
    out[:, :3, :3], out[:, :3, 3] = Rs, ts
    return list(out)


def verify_views(
    verifier: ModelVerifier,
    views: list[View],
    starts: list[np.ndarray],
    polish: int = 4,
    margin: float | None = None,
) -> Verification:
    """The best pose over all `views` from `starts` (4x4 model-to-world) by its mean score over
    the views, as a Verification in the first view's camera frame (as one view's verification
    is). Each view polishes the starts by ICP on its own points and keeps its `polish` best;
    every pose kept is polished again on all the views' points together, and all of them are
    then scored in every view. `margin`: the confidence margin (default:
    `mean_margin` of the one-view verifier's)."""
    if not views:
        raise ValueError("verification needs at least one view")
    to_camera = [np.linalg.inv(v.camera_to_world) for v in views]
    pool: list[np.ndarray] = [np.asarray(T, dtype=float) for T in starts]
    for view, w2c in zip(views, to_camera, strict=True):
        if len(view.observation.points) < 6:
            continue  # a view that saw too little of it only scores
        local = [_in_camera(T, w2c) for T in starts]
        ranked = verifier.hypotheses(view.observation, local, coarse=False)[:polish]
        pool += [world_pose(h.R, h.t, view.camera_to_world) for h in ranked]
    pool += _polished_together(verifier, views, pool)
    totals = np.zeros(len(pool))
    first_view = []
    for view, w2c in zip(views, to_camera, strict=True):
        poses = [_in_camera(T, w2c) for T in pool]
        Rs, ts = np.stack([R for R, _ in poses]), np.stack([t for _, t in poses])
        scores = score_many(
            verifier.model, view.observation, Rs, ts, verifier.cfg.score, verifier.fast.tree
        )
        first_view = first_view or scores
        totals += np.array([s.total for s in scores]) / len(views)
    ranked = []
    for k in np.argsort(-totals, kind="stable"):
        R, t = _in_camera(pool[k], to_camera[0])
        ranked.append(Hypothesis(R, t, replace(first_view[k], total=float(totals[k])), "views"))
    if margin is None:
        margin = mean_margin(verifier.cfg.margin, len(views))
    return verifier.verdict(ranked[0], ranked[1:], margin)
