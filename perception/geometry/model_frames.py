"""The rigid transform between two models of one object that sit in different frames: a user's
model (a scan, say) and the model a network was trained on. A network's pose is the pose of
its training model's frame; on a model whose origin and axes differ (the scanned YCB objects of
pybullet-object-models lie with other axes than YCB-Video's) that pose must be carried over,
or every pose is off by the difference however well the network sees.

    T = frame_between(user_points, trained_points).T   # x_trained = T @ x_user
    pose_user = pose_trained @ T

The transform is found from geometry alone: the two clouds' principal axes matched in each of
the 24 ways that keep a right-handed frame, each refined by point-to-point ICP (trimesh), the
best by their mean distance. Geometry cannot tell a symmetric shape's turns apart (a can about
its axis); the turn it picks is as good as any other for ADD-S, not for ADD.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from perception.geometry.icp import cube_rotations

# An alignment must beat the models' own frames by this much (mean distance) to be taken: two
# samples of one surface lie a millimetre or two apart, and a near-symmetric shape aligns
# almost as well turned, so that a model already in the trained frame keeps it.
MARGIN_M = 0.001


@dataclass(frozen=True)
class FrameAlignment:
    T: np.ndarray  # 4x4: a point of the user's model -> the same point in the trained model's frame
    residual_m: float  # mean distance of the user's model, so moved, to the trained model
    same_frame: bool  # the models already coincided: T is the identity


def _principal_axes(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    centre = points.mean(axis=0)
    _, vectors = np.linalg.eigh(np.cov((points - centre).T))
    if np.linalg.det(vectors) < 0:
        vectors[:, 0] = -vectors[:, 0]
    return centre, vectors


def frame_between(
    user: np.ndarray, trained: np.ndarray, samples: int = 1500, seed: int = 0
) -> FrameAlignment:
    """How to carry a point of the `user` model (N, 3, metres) into the frame of the `trained`
    model (M, 3) of the same object."""
    import trimesh

    rng = np.random.default_rng(seed)
    user, trained = np.asarray(user, np.float64), np.asarray(trained, np.float64)
    u = user[rng.choice(len(user), min(samples, len(user)), replace=False)]
    t = trained[rng.choice(len(trained), min(samples, len(trained)), replace=False)]
    to_trained = cKDTree(trained)

    def distance(T: np.ndarray) -> float:  # symmetric mean distance, each sample to a full cloud
        moved = user @ T[:3, :3].T + T[:3, 3]
        return 0.5 * (
            to_trained.query(u @ T[:3, :3].T + T[:3, 3])[0].mean()
            + cKDTree(moved).query(t)[0].mean()
        )

    own = distance(np.eye(4))
    cu, vu = _principal_axes(u)
    ct, vt = _principal_axes(t)
    best = (np.inf, np.eye(4))
    for flip in cube_rotations():
        start = np.eye(4)
        start[:3, :3] = vt @ flip @ vu.T
        start[:3, 3] = ct - start[:3, :3] @ cu
        T, _, _ = trimesh.registration.icp(u, t, initial=start, max_iterations=30, scale=False)
        residual = distance(T)
        if residual < best[0]:
            best = (residual, T)
    if own <= best[0] + MARGIN_M:
        return FrameAlignment(np.eye(4), own, True)
    # the winner polished on the whole clouds
    T, _, _ = trimesh.registration.icp(
        user, trained, initial=best[1], max_iterations=60, scale=False
    )
    return FrameAlignment(T, float(distance(T)), False)


VERSION = 2  # raise when how an alignment is found changes: the kept ones are then stale


def kept_frame_between(user: np.ndarray, trained: np.ndarray) -> FrameAlignment:
    """`frame_between`, kept on disk by the two models' content (`scenes.disk_cache`): an
    object set is aligned once per machine, not once per episode."""
    from scenes import disk_cache

    user, trained = np.asarray(user, np.float64), np.asarray(trained, np.float64)
    key = disk_cache.content_key([user, trained], f"{VERSION} {MARGIN_M}")
    path = disk_cache.cache_root() / "model_frames" / f"{key}.npz"

    def compute() -> dict[str, np.ndarray]:
        a = frame_between(user, trained)
        return {"T": a.T, "residual_m": np.array(a.residual_m), "same": np.array(a.same_frame)}

    kept = disk_cache.memoised(path, compute)
    return FrameAlignment(np.asarray(kept["T"]), float(kept["residual_m"]), bool(kept["same"]))


def carry_pose(R: np.ndarray, t: np.ndarray, T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The pose (R, t) of the trained model's frame as the pose of the user's model:
    x_cam = R (T x_user) + t."""
    return R @ T[:3, :3], R @ T[:3, 3] + t
