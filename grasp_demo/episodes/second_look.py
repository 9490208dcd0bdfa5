"""A second look: where verification leaves a target's pose ambiguous, the hand camera looks
again from the view where the poses still in the running would look most different.

Candidate views ring the estimated object at `distance` (inside the D405's range), at a few
elevations and azimuths, each looking at the object's centre, in two rolls about the optical
axis. Each is judged by rendering the model's samples under every pose in the running from
there (a coarse z-buffer): the share of the pixels either pose covers where the two differ,
in depth by more than `tolerance` or in colour, against the pose chosen, the least over the
rivals (the view must tell every rival apart). The views are tried best first until one is
reachable without coming near the table or an object; none is worth the trip below
`min_disagreement`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import cv2
import numpy as np

from grasp_demo.episodes.options import LOOKS
from perception.verification.verifier import VerifierConfig
from scenes.camera import CameraIntrinsics, look_at

# The default margin after a look, as an episode's configuration records it: the one view's over
# the square root of the views (perception.verification.multiview.mean_margin)
MEAN_MARGIN = f"{VerifierConfig.margin:g}/sqrt(views)"


@dataclass(frozen=True)
class SecondLookConfig:
    distance: float = 0.30  # metres from the camera to the object's centre
    elevations_deg: tuple[float, ...] = (45.0, 65.0, 85.0)
    azimuths: int = 8
    scale: float = 0.125  # of the hand camera's resolution, for judging the views
    tolerance: float = 0.01  # metres: depths closer than this agree
    min_disagreement: float = 0.05
    max_tries: int = 12  # views checked for reach (an IK solve each) before giving up
    # Views taken at most while the pose stays ambiguous, each against the rivals the views
    # before left; a view whose camera is within `apart` metres of one taken is not taken again.
    # Two, chosen on validation seeds 5000-5149 (docs/grasping.md): the share of targets still
    # ambiguous when planned 15.0% with one, 12.7% with two, against 25.6% without a look.
    looks: int = LOOKS
    apart: float = 0.05
    # The score margin (of the mean over the views) above which the pose is confident; None:
    # the one view's (0.3) over the square root of the number of views
    # (perception.verification.multiview.mean_margin).
    margin: float | None = None


@dataclass(frozen=True)
class ChosenView:
    camera_to_world: np.ndarray  # 4x4, OpenCV axes
    q: np.ndarray  # the robot's configuration there (nq,)
    disagreement: float


def candidate_views(centre: np.ndarray, cfg: SecondLookConfig) -> list[np.ndarray]:
    """Camera poses (4x4 camera-to-world, OpenCV axes) looking at `centre` from the ring of
    elevations and azimuths, each in two rolls (the arm reaches one or the other)."""
    views = []
    for elevation in np.radians(cfg.elevations_deg):
        for azimuth in np.linspace(0, 2 * np.pi, cfg.azimuths, endpoint=False):
            ray = np.array(
                [
                    np.cos(elevation) * np.cos(azimuth),
                    np.cos(elevation) * np.sin(azimuth),
                    np.sin(elevation),
                ]
            )
            # Straight down, "up" is undefined: any horizontal direction serves.
            up = (0.0, 0.0, 1.0) if elevation < np.radians(89) else (1.0, 0.0, 0.0)
            pose = look_at(centre + cfg.distance * ray, centre, up)
            rolled = pose.copy()
            rolled[:3, :2] *= -1  # the same view turned half a turn about its axis
            views += [pose, rolled]
    return views


def rendered(
    points: np.ndarray,
    normals: np.ndarray,
    colours: np.ndarray,
    model_to_camera: np.ndarray,
    K: np.ndarray,
    shape: tuple[int, int],
) -> tuple[np.ndarray, np.ndarray]:
    """A z-buffer of the model's samples facing the camera: (h, w) depth (0: none) and
    (h, w, 3) colour."""
    R, t = model_to_camera[:3, :3], model_to_camera[:3, 3]
    p = points @ R.T + t
    facing = np.einsum("ij,ij->i", normals @ R.T, p) < 0
    z = p[:, 2]
    h, w = shape
    ok = facing & (z > 1e-3)
    u = np.rint(K[0, 0] * p[ok, 0] / z[ok] + K[0, 2]).astype(int)
    v = np.rint(K[1, 1] * p[ok, 1] / z[ok] + K[1, 2]).astype(int)
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    u, v, zi, ci = u[inside], v[inside], z[ok][inside], colours[ok][inside]
    order = np.argsort(-zi, kind="stable")  # far first: the nearest sample is written last
    depth, colour = np.zeros(shape), np.zeros((h, w, 3))
    depth[v[order], u[order]] = zi[order]
    colour[v[order], u[order]] = ci[order]
    return depth, colour


def disagreement(
    model, poses: list[np.ndarray], camera_to_world: np.ndarray, K: np.ndarray, shape, tol: float
) -> float:
    """How differently the first pose and the others (4x4 model-to-world) look from the camera:
    the least over the others of the share of covered pixels that differ in depth or colour."""
    world_to_cam = np.linalg.inv(camera_to_world)
    images = [
        rendered(model.points, model.normals, model.colours, world_to_cam @ T, K, shape)
        for T in poses
    ]
    d0, c0 = images[0]
    shares = []
    for dk, ck in images[1:]:
        covered = (d0 > 0) | (dk > 0)
        both = (d0 > 0) & (dk > 0)
        shape_differs = covered & ~both | both & (np.abs(d0 - dk) > tol)
        colour_differs = both & ~shape_differs
        colour = np.abs(c0 - ck).mean(axis=-1)[colour_differs].sum()
        shares.append((shape_differs.sum() + colour) / max(int(covered.sum()), 1))
    return float(min(shares)) if shares else 0.0


def pose_mask(model, poses: list[np.ndarray], frame, grow: int = 4, tol: float = 0.02):
    """The target's mask in a view from where its poses (4x4 model-to-world) say it is: the
    pixels within `grow` of any pose's rendered silhouette whose observed depth lies within
    `tol` of that pose's surface there (what stands in front, or behind, is left out). The
    segmentation network was trained on the fixed camera's views and does not find objects
    in the hand camera's close-ups; the poses in the running are all where the object is."""
    world_to_cam = np.linalg.inv(frame.camera_to_world)
    kernel = np.ones((2 * grow + 1, 2 * grow + 1), np.uint8)
    h, w = frame.depth.shape
    mask = np.zeros((h, w), bool)
    for T in poses:
        depth, _ = rendered(
            model.points, model.normals, model.colours, world_to_cam @ T, frame.K, (h, w)
        )
        # the surface's depth range around each pixel, over `grow` pixels (0 / inf: none)
        deepest = cv2.dilate(np.where(depth > 0, depth, 0).astype(np.float32), kernel)
        nearest = -cv2.dilate(np.where(depth > 0, -depth, -np.inf).astype(np.float32), kernel)
        d = frame.depth
        mask |= (d > 0) & (deepest > 0) & (d > nearest - tol) & (d < deepest + tol)
    return mask


def choose_view(
    model,
    poses: list[np.ndarray],
    intrinsics: CameraIntrinsics,
    reach: Callable[[np.ndarray], np.ndarray | None],
    cfg: SecondLookConfig = SecondLookConfig(),
    taken: Sequence[np.ndarray] = (),
) -> ChosenView | None:
    """The most telling view of `poses` (the chosen one first, then its rivals) that `reach`
    (a camera pose -> the robot's configuration there, or None) can reach, other than the
    views `taken` (4x4 camera-to-world); None if no view tells them apart by
    `min_disagreement`."""
    s = cfg.scale
    K = intrinsics.K * np.array([[s], [s], [1.0]])
    shape = (int(intrinsics.height * s), int(intrinsics.width * s))
    centre = poses[0][:3, :3] @ model.centroid + poses[0][:3, 3]
    views = [
        v
        for v in candidate_views(centre, cfg)
        if all(np.linalg.norm(v[:3, 3] - t[:3, 3]) > cfg.apart for t in taken)
    ]
    scores = [disagreement(model, poses, view, K, shape, cfg.tolerance) for view in views]
    best_first = np.argsort(scores, kind="stable")[::-1][: cfg.max_tries]
    for k in best_first:
        if scores[k] < cfg.min_disagreement:
            return None
        q = reach(views[k])
        if q is not None:
            return ChosenView(views[k], q, float(scores[k]))
    return None
