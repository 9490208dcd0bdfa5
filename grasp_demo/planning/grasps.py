"""Antipodal grasp candidates for the Panda hand, computed from an object's model in its own frame.

A candidate is a tool-centre-point pose in the object frame: z is the approach
direction (out of the palm, between the fingers), y the closing axis. Pairs of
surface points whose normals lie inside each other's friction cone give the
closing axis and width; approach directions are sampled around that axis.
The pairs are spread over the object (drawn cell by cell of their midpoints),
so that small parts a hand can take (a bottle's cap, a handle, a rim) keep
pairs beside the many across a large body; every candidate of those pairs is
kept.
Candidates whose hand or swept fingers would pass through the object are
dropped, and so are those whose closing fingers would meet the object far from the
contacts first (a mug's foot, whose edge gives a narrow pair beside the body that
fills the fingers' way); the rest are scored for robustness. Results are cached on disk by
the model's content, so any object set in the YCB-Video layout works.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import trimesh

from scenes import disk_cache
from scenes.disk_cache import cache_root, content_key
from scenes.objects.model import ObjectModel
from scenes.profiling import timed

# Panda hand geometry relative to the TCP, metres (panda.md; scenes.robot.panda).
MAX_OPENING = 0.08
FINGER_THICKNESS = 0.02  # inner pad face to the outside of the finger
FINGER_HALF_DEPTH = 0.0105  # finger half-extent along the hand's x
FINGERTIP = 0.011  # fingertips past the TCP along the approach
FINGER_LENGTH = 0.056  # finger base to fingertip
PALM = (0.025, 0.1, 0.058)  # half x, half y, depth of the palm behind the fingers
VERSION = 6  # part of the cache key: bump when the sampling or the checks change


@dataclass(frozen=True)
class GraspConfig:
    surface_samples: int = 1200
    friction_deg: float = 20.0  # half-angle of the friction cone used for antipodality
    min_width: float = 0.004
    max_width: float = MAX_OPENING - 0.004  # leave room to open around the object
    approaches: int = 12  # approach directions around each closing axis
    approach_clearance: float = 0.10  # the pre-grasp stands this far back along the approach
    max_pairs: int = 500
    # metres: pairs are drawn cell by cell of this size (their midpoints), the best of every
    # cell first, so that no part of the object goes without
    cell: float = 0.02
    # The TCP may stand back from the contacts along the approach, so that contacts fall on the
    # lower part of the pads and the fingertips clear the table under low objects.
    depth_offsets: tuple[float, ...] = (0.0, 0.006, 0.010)
    # The best this many candidates, or None: all of them (at most max_pairs x approaches x
    # depth offsets). A cut by score alone would drop the grasps a pose needs: the score does not
    # see the table, and a marker lying down is taken only from above with the contact low.
    keep: int | None = None
    # metres: a candidate is dropped where the object's spread between the closing fingers
    # exceeds the contacts' width by more (`closing_width`)
    closing_excess: float = 0.02
    seed: int = 0


@dataclass(frozen=True)
class GraspSet:
    poses: np.ndarray  # (K, 4, 4) TCP poses in the object frame
    widths: np.ndarray  # (K,) distance between the contact points
    scores: np.ndarray  # (K,) in (0, 1], higher is more robust
    # (K,) each candidate's chance to hold from earlier trials (grasp_demo.planning.experience),
    # or None: no trials known
    held: np.ndarray | None = None

    def __len__(self) -> int:
        return len(self.scores)

    @property
    def feasible(self) -> bool:
        return len(self) > 0


def _frames_around(axis: np.ndarray, n: int) -> np.ndarray:
    """n rotations whose y column is `axis` and whose z columns turn around it."""
    helper = np.array([1.0, 0, 0]) if abs(axis[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(axis, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(axis, e1)
    phi = np.linspace(0, 2 * np.pi, n, endpoint=False)[:, None]
    z = np.cos(phi) * e1 + np.sin(phi) * e2
    x = np.cross(axis, z)
    return np.stack([x, np.broadcast_to(axis, z.shape), z], axis=2)


def hand_collides(
    points_tcp: np.ndarray, clearance: float, opening: float = MAX_OPENING, margin: float = 0.0
) -> np.ndarray:
    """Whether the hand open to `opening` at a TCP pose, and its fingers swept in from `clearance`
    back along the approach, would pass within `margin` of any of `points_tcp` (..., N, 3) in
    TCP frames."""
    x, y, z = points_tcp[..., 0], points_tcp[..., 1], points_tcp[..., 2]
    inner = opening / 2
    fingers = (
        (np.abs(x) < FINGER_HALF_DEPTH + 0.002 + margin)
        & (np.abs(y) > inner - 0.001 - margin)
        & (np.abs(y) < inner + FINGER_THICKNESS + margin)
        & (z < FINGERTIP + margin)
        & (z > -clearance - FINGER_LENGTH)
    )
    palm_front = FINGERTIP - FINGER_LENGTH
    palm = (
        (np.abs(x) < PALM[0] + margin)
        & (np.abs(y) < PALM[1] + margin)
        & (z < palm_front + margin)
        & (z > palm_front - PALM[2] - clearance)
    )
    return (fingers | palm).any(axis=-1)


def closing_width(points_tcp: np.ndarray, opening: float = MAX_OPENING) -> np.ndarray:
    """(...,) where the open fingers closing on the points (..., N, 3) in TCP frames stop: the
    spread along the closing axis (y) of the points in the fingers' way (between their inner
    faces, over their depth and length); 0 where there are none. The contacts' width where
    the fingers meet the contacts first, more where something else is in their way."""
    x, y, z = points_tcp[..., 0], points_tcp[..., 1], points_tcp[..., 2]
    between = (
        (np.abs(x) < FINGER_HALF_DEPTH)
        & (np.abs(y) < opening / 2)
        & (z < FINGERTIP)
        & (z > FINGERTIP - FINGER_LENGTH)
    )
    top = np.where(between, y, -np.inf).max(axis=-1, initial=-np.inf)
    bottom = np.where(between, y, np.inf).min(axis=-1, initial=np.inf)
    return np.where(between.any(axis=-1), top - bottom, 0.0)


@timed("grasp candidates")
def compute_grasps(model: ObjectModel, cfg: GraspConfig = GraspConfig()) -> GraspSet:
    mesh = trimesh.Trimesh(model.vertices, model.faces, process=False)
    pts, face = trimesh.sample.sample_surface(mesh, cfg.surface_samples, seed=cfg.seed)
    # Plain arrays: trimesh's tracked arrays make every small operation below several times
    # slower.
    pts, normals = np.asarray(pts), np.asarray(mesh.face_normals[face])
    # Every pair i < j (row by row) within the hand's widths: its width w, its closing axis u
    # from p_i to p_j, and whether the closing force at each contact points into the object.
    ii, jj = np.triu_indices(len(pts), 1)
    d = pts[jj] - pts[ii]
    w = np.linalg.norm(d, axis=-1)
    fits = (w > cfg.min_width) & (w < cfg.max_width)
    ii, jj, d, w = ii[fits], jj[fits], d[fits], w[fits]
    u = d / np.maximum(w, 1e-9)[:, None]
    cos = np.cos(np.radians(cfg.friction_deg))
    in_i = np.einsum("nk,nk->n", u, -normals[ii])
    in_j = np.einsum("nk,nk->n", u, normals[jj])
    ok = (in_i > cos) & (in_j > cos)
    ii, jj, w, u = ii[ok], jj[ok], w[ok], u[ok]
    empty = GraspSet(np.zeros((0, 4, 4)), np.zeros(0), np.zeros(0))
    if len(ii) == 0:
        return empty
    quality = np.minimum(in_i[ok], in_j[ok])
    rng = np.random.default_rng(cfg.seed)
    if len(ii) > cfg.max_pairs:
        # Weighted by quality with random keys (Efraimidis-Spirakis), then cell by cell.
        keys = rng.random(len(ii)) ** (1.0 / np.maximum(quality, 1e-9))
        pick = spread(cells((pts[ii] + pts[jj]) / 2, cfg.cell), keys, cfg.max_pairs)
        ii, jj, w, u, quality = ii[pick], jj[pick], w[pick], u[pick], quality[pick]
    com = model.mass_properties.com
    check = model.points[:: max(1, len(model.points) // 1200)]
    depths = np.asarray(cfg.depth_offsets)
    rots_kept, centres_kept, widths, scores = [], [], [], []
    for i, j, q, width, axis in zip(ii, jj, quality, w, u, strict=True):
        contact = (pts[i] + pts[j]) / 2
        rots = _frames_around(axis, cfg.approaches)
        off_axis = np.linalg.norm(np.cross(com - contact, axis))
        score = (
            q * np.exp(-off_axis / 0.05) * (0.5 + 0.5 * min(1.0, (cfg.max_width - width) / 0.02))
        )
        # (D * K, 3, 3) and (D * K, 3): every approach at every depth offset, depth first;
        # each contact backed off along its approach by the offset
        R = np.tile(rots, (len(depths), 1, 1))
        centres = contact - np.repeat(depths, len(rots))[:, None] * R[:, :, 2]
        # (D * K, N, 3) the points in each candidate's TCP frame: x R, a batched matrix
        # product (30 times einsum's speed here)
        local = (check[None] - centres[:, None]) @ R
        free = ~hand_collides(local, cfg.approach_clearance)
        free[free] = closing_width(local[free]) - width <= cfg.closing_excess
        n = np.count_nonzero(free.reshape(len(depths), -1), axis=1)
        rots_kept.append(R[free])
        centres_kept.append(centres[free])
        widths += [width] * int(n.sum())
        # contacts off the pad centre: a bit worse
        scores += [
            score * (1.0 - 2.0 * d) for d, k in zip(depths, n, strict=True) for _ in range(k)
        ]
    poses = np.tile(np.eye(4), (len(widths), 1, 1))
    if len(widths):
        poses[:, :3, :3] = np.concatenate(rots_kept)
        poses[:, :3, 3] = np.concatenate(centres_kept)
    if not widths:
        return empty
    order = np.argsort(scores)[::-1][: cfg.keep]
    return GraspSet(poses[order], np.asarray(widths)[order], np.asarray(scores)[order])


def cells(points: np.ndarray, size: float) -> np.ndarray:
    """(N, 3) integer indices of the grid cells of `size` metres holding `points` (N, 3)."""
    return np.floor(points / size).astype(np.int64)


def spread(keys: np.ndarray, value: np.ndarray, n: int) -> np.ndarray:
    """Indices of at most `n` items, drawn group by group of equal `keys` rows (N, k): every
    group's highest `value` first, then every group's second, and so on."""
    _, which = np.unique(keys, axis=0, return_inverse=True)
    which = which.ravel()
    order = np.lexsort((-value, which))  # by group, best first within each
    first = np.r_[0, np.flatnonzero(np.diff(which[order])) + 1]
    rank = np.empty(len(keys), np.int64)
    rank[order] = np.arange(len(order)) - np.repeat(first, np.diff(np.r_[first, len(order)]))
    return np.lexsort((-value, rank))[:n]


def memoised(
    model: ObjectModel, key: str, compute: Callable[[], GraspSet], cache: Path | None = None
) -> GraspSet:
    """`compute()`'s candidates, kept on disk under the model's geometry and `key` (the kind of
    candidates, their version and configuration): written atomically, read back next time."""
    digest = content_key([model.vertices, model.faces, model.points], key)
    path = (cache or cache_root() / "grasps") / f"{model.name}_{digest}.npz"

    def arrays() -> dict[str, np.ndarray]:
        g = compute()
        return {"poses": g.poses, "widths": g.widths, "scores": g.scores}

    z = disk_cache.memoised(path, arrays)
    return GraspSet(z["poses"], z["widths"], z["scores"])


def cached_grasps(
    model: ObjectModel, cfg: GraspConfig = GraspConfig(), cache: Path | None = None
) -> GraspSet:
    """`compute_grasps`, memoised on disk by the model's geometry and the configuration."""
    key = repr((VERSION, sorted(asdict(cfg).items())))
    return memoised(model, key, lambda: compute_grasps(model, cfg), cache)
