"""How much of an object the camera sees: the invisible surface percentage of the W-PoseNet and
DenseFusion papers' occlusion figures, from the model's points and the rendered depth.

A model point projected with the true pose is seen where the depth image at its pixel is within
`tolerance` (2 cm, as the paper) of the point's own depth. The paper counts every sampled point,
so an unoccluded object is already about half invisible (its far side); here the points are
counted over those that pass the same test against the object rendered alone, so that 0% is an
object nothing else hides and 100% one hidden entirely, as the figure's axis reads.
"""

from __future__ import annotations

import numpy as np

from scenes.camera import CameraIntrinsics

TOLERANCE = 0.02  # metres: the paper's h


def seen_points(
    points_cam: np.ndarray,
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    tolerance: float = TOLERANCE,
) -> np.ndarray:
    """(N,) bool: which camera-frame points the depth image shows, |d(p) - z| <= tolerance at
    their pixel (a point outside the image, behind the camera or where depth is 0 is unseen)."""
    z = points_cam[:, 2]
    ahead = z > 1e-6
    uv = intrinsics.project(np.where(ahead[:, None], points_cam, 1.0))
    u, v = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
    h, w = depth.shape
    inside = ahead & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    d = np.zeros_like(z)
    d[inside] = depth[v[inside], u[inside]]
    return inside & (d > 0) & (np.abs(d - z) <= tolerance)


def invisible_surface(
    points_model: np.ndarray,
    model_to_camera: np.ndarray,
    depth: np.ndarray,
    depth_alone: np.ndarray,
    intrinsics: CameraIntrinsics,
    tolerance: float = TOLERANCE,
) -> float:
    """The share (0 to 1) of the surface the object shows when alone that the scene's depth
    hides: 1 - |seen in `depth` and alone| / |seen in `depth_alone`|; 1.0 where even alone
    nothing is seen (outside the view)."""
    pts = points_model @ model_to_camera[:3, :3].T + model_to_camera[:3, 3]
    own = seen_points(pts, depth_alone, intrinsics, tolerance)
    if not own.any():
        return 1.0
    seen = own & seen_points(pts, depth, intrinsics, tolerance)
    return float(1.0 - seen.sum() / own.sum())
