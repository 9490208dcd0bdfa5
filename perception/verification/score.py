"""How well a pose hypothesis explains the observation: depth and silhouette agreement of the
model's visible surface, colour agreement of its texture with the image, and the share of the
observed points it explains.

For a hypothesis (R, t), each model sample x with normal n lands at p = R x + t, facing the
camera when (R n) . p < 0, at pixel pi(p). With d the observed depth there:

- occluded: d < p_z - tol (something is in front): the sample does not count at all;
- explained: |d - p_z| <= tol and pi(p) inside the object's mask;
- silhouette = explained / (facing, in the image, with depth, not occluded);
- colour = the mean over channels of the normalised cross-correlation between the samples'
  texture colours and the image at their pixels, over the explained samples (invariant to
  the scene's lighting gain and offset per channel);
- fitness = the share of observed points within `inlier` of the model.

- fine = the same correlation between the fine print of the texture (each sample's colour
  less the mean within 12 mm) and of the image (less its Gaussian blur, sigma 8 px): shading
  across a curved surface and broad colour bands, alike in look-alike poses, cancel;

score = colour_weight * colour + fine_weight * fine + silhouette_weight * silhouette
        + fitness_weight * fitness.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from perception.verification.appearance import TexturedModel


@dataclass(frozen=True)
class ScoreConfig:
    tolerance: float = 0.01  # metres between the model's and the observed depth
    inlier: float = 0.005  # metres from an observed point to the model
    colour_weight: float = 1.0
    # The texture's fine print against the image's (each less its local mean): what tells a
    # can's turns apart when broad bands and shading dominate its colours.
    fine_weight: float = 1.0
    silhouette_weight: float = 0.5
    fitness_weight: float = 0.5
    min_samples: int = 30  # fewer explained samples: no colour evidence (colour 0)


@dataclass(frozen=True)
class Observation:
    """What the camera saw of one object: the image (uint8, as rendered), depth (metres, 0
    where missing), the object's mask, K, and its observed points in the camera frame."""

    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    K: np.ndarray
    points: np.ndarray
    detail: np.ndarray  # the image (0..1) less its Gaussian blur (sigma 8 px) around the object
    detail_origin: tuple[int, int]  # (row, column) of detail's first pixel in the image

    def colours_at(self, pixel: np.ndarray) -> np.ndarray:
        """(n, 3) colours in 0..1 at flat pixel indices (row * width + column)."""
        return self.rgb.reshape(-1, 3)[pixel] * np.float32(1 / 255)

    @classmethod
    def from_frame(
        cls, rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, K: np.ndarray, points: int = 400
    ) -> Observation:
        """At most `points` observed points, drawn uniformly (seeded) from the mask's pixels
        with depth: enough to fix a rigid pose."""
        depth = np.where(np.isfinite(depth), depth, 0.0)  # NaN or infinite: missing
        mask = np.asarray(mask, dtype=bool)
        box = _box(mask)
        y0, x0, y1, x1 = box if box else (0, 0, 0, 0)
        vs, us = np.nonzero(mask[y0:y1, x0:x1] & (depth[y0:y1, x0:x1] > 0))
        keep = np.random.default_rng(0).permutation(len(vs))[:points]
        vs, us = vs[keep] + y0, us[keep] + x0
        z = depth[vs, us].astype(np.float64)
        pts = np.stack([(us - K[0, 2]) / K[0, 0] * z, (vs - K[1, 2]) / K[1, 1] * z, z], 1)
        detail, origin = _detail(rgb, box)
        return cls(np.asarray(rgb), depth, mask, K, pts, detail, origin)


def _box(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    """(row0, col0, row1, col1), ends exclusive, of the mask's pixels; None when it has none.
    From its rows' and columns' any(): a tenth of the cost of finding every pixel."""
    rows, cols = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(rows) == 0:
        return None
    return int(rows[0]), int(cols[0]), int(rows[-1]) + 1, int(cols[-1]) + 1


def _detail(rgb: np.ndarray, box, sigma: float = 8.0, pad: int = 24):
    """The image (0..1) less its Gaussian blur, over the mask's box grown by `pad` pixels: fine
    print without the shading across a curved surface."""
    if box is None:
        return np.zeros((1, 1, 3), np.float32), (0, 0)
    y0, x0 = max(0, box[0] - pad), max(0, box[1] - pad)
    y1, x1 = min(rgb.shape[0], box[2] + pad), min(rgb.shape[1], box[3] + pad)
    crop = rgb[y0:y1, x0:x1].astype(np.float32) / 255.0
    return crop - cv2.GaussianBlur(crop, (0, 0), sigma), (y0, x0)


@dataclass(frozen=True)
class Score:
    total: float
    colour: float
    silhouette: float
    fitness: float
    fine: float = 0.0


def ncc(a: np.ndarray, b: np.ndarray) -> float:
    """Mean over channels of the normalised cross-correlation of (n, 3) colours; channels flat in
    either are left out (0 when all are)."""
    a, b = a - a.mean(axis=0), b - b.mean(axis=0)
    den = np.sqrt((a * a).sum(axis=0) * (b * b).sum(axis=0))
    ok = den > 1e-9
    return float(((a * b).sum(axis=0)[ok] / den[ok]).mean()) if ok.any() else 0.0


def score(
    model: TexturedModel,
    obs: Observation,
    R: np.ndarray,
    t: np.ndarray,
    cfg: ScoreConfig,
    nearest=None,
) -> Score:
    """`nearest` (a KD-tree or `NearestGrid` over the model's points) finds each observed
    point's model point; the model's own KD-tree by default."""
    p = model.points @ R.T + t
    facing = np.einsum("ij,ij->i", model.normals @ R.T, p) < 0
    z = p[:, 2]
    K = obs.K
    h, w = obs.depth.shape
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.rint(K[0, 0] * p[:, 0] / z + K[0, 2])
        v = np.rint(K[1, 1] * p[:, 1] / z + K[1, 2])
    inside = facing & (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    ui, vi = u[inside].astype(int), v[inside].astype(int)
    d = obs.depth[vi, ui]
    zi = z[inside]
    counted = (d > 0) & (d >= zi - cfg.tolerance)
    explained = counted & (np.abs(d - zi) <= cfg.tolerance) & obs.mask[vi, ui]
    silhouette = float(explained.sum() / counted.sum()) if counted.any() else 0.0
    colour = fine_colour = 0.0
    if explained.sum() >= cfg.min_samples:
        seen = obs.colours_at(vi[explained] * w + ui[explained])
        colour = ncc(model.colours[inside][explained], seen)
        oy, ox = obs.detail_origin
        seen_fine = obs.detail[vi[explained] - oy, ui[explained] - ox]
        fine_colour = ncc(model.detail[inside][explained], seen_fine)
    dist, _ = (nearest or model.tree).query((obs.points - t) @ R)
    fitness = float((dist < cfg.inlier).mean()) if len(dist) else 0.0
    total = (
        cfg.colour_weight * colour
        + cfg.fine_weight * fine_colour
        + cfg.silhouette_weight * silhouette
        + cfg.fitness_weight * fitness
    )
    return Score(total, colour, silhouette, fitness, fine_colour)


def _grouped_ncc(group: np.ndarray, a: np.ndarray, b: np.ndarray, n_groups: int) -> np.ndarray:
    """`ncc` of the rows of each group at once: a and b (n, 3) colours, group (n,) the group of
    each row -> (n_groups,). Sums per group by `np.bincount` (float64), no (group, row) arrays."""
    n = np.maximum(np.bincount(group, minlength=n_groups), 1).astype(np.float64)
    corr = np.zeros((n_groups, 3))
    ok = np.zeros((n_groups, 3), bool)
    for c in range(3):
        x, y = a[:, c].astype(np.float64), b[:, c].astype(np.float64)
        sx = np.bincount(group, x, n_groups)
        sy = np.bincount(group, y, n_groups)
        cov = np.bincount(group, x * y, n_groups) - sx * sy / n
        vx = np.maximum(np.bincount(group, x * x, n_groups) - sx * sx / n, 0)
        vy = np.maximum(np.bincount(group, y * y, n_groups) - sy * sy / n, 0)
        den = np.sqrt(vx * vy)
        ok[:, c] = den > 1e-9
        corr[:, c] = np.where(ok[:, c], cov / np.where(ok[:, c], den, 1.0), 0.0)
    count = ok.sum(axis=1)
    return np.where(count > 0, corr.sum(axis=1) / np.maximum(count, 1), 0.0)


def _fitness_many(points: np.ndarray, Rs: np.ndarray, ts: np.ndarray, inlier: float, nearest):
    """Each hypothesis's share of the observed `points` within `inlier` of the model, the
    points moved into the model's frame and matched by `nearest`: (H,)."""
    n_obs, H = len(points), len(Rs)
    if n_obs == 0:
        return np.zeros(H)
    # (o - t) R = o R - t R for every hypothesis, as one product: (N, H, 3).
    q = (points @ Rs.transpose(1, 0, 2).reshape(3, 3 * H)).reshape(n_obs, H, 3)
    q -= np.einsum("hi,hij->hj", ts, Rs)
    dist, _ = nearest.query(q.reshape(-1, 3))
    return (dist.reshape(n_obs, H) < inlier).mean(axis=0)


def score_many(
    model: TexturedModel,
    obs: Observation,
    Rs: np.ndarray,
    ts: np.ndarray,
    cfg: ScoreConfig,
    nearest=None,
) -> list[Score]:
    """`score` of H hypotheses (H, 3, 3), (H, 3) at once: the same numbers, from one matrix
    product that places every sample under every hypothesis and flat arrays of the samples in
    view (verification scores dozens of hypotheses per object)."""
    Rs, ts = np.asarray(Rs, dtype=np.float64), np.asarray(ts, dtype=np.float64)
    H = len(Rs)
    if H == 0:
        return []
    # Row 3h + i of the stacked rotations gives coordinate i of every sample under hypothesis h.
    p = (Rs.reshape(3 * H, 3) @ model.points.T).reshape(H, 3, -1) + ts[:, :, None]
    z = p[:, 2]
    # (R n) . (R m + t) = n . m + n . (R^T t): facing the camera without rotating the normals.
    Rt_t = np.einsum("hji,hj->hi", Rs, ts)
    facing = (Rt_t @ model.normals.T + np.einsum("ij,ij->i", model.normals, model.points)) < 0
    K = obs.K
    h, w = obs.depth.shape
    # Flat indices: one-dimensional gathers from p cost a third of 2D ones from its views.
    M = p.shape[2]
    seen = np.flatnonzero(facing & (z > 0))
    hyp, sample = np.divmod(seen, M)
    at = seen + hyp * (2 * M)  # sample's x in p, flat; y and z follow M and 2M later
    flat = p.reshape(-1)
    zf = flat.take(at + 2 * M)
    u = np.rint(K[0, 0] * flat.take(at) / zf + K[0, 2])
    v = np.rint(K[1, 1] * flat.take(at + M) / zf + K[1, 2])
    inside = (u >= 0) & (u < w) & (v >= 0) & (v < h)
    hyp, sample, zf = hyp[inside], sample[inside], zf[inside]
    ui, vi = u[inside].astype(np.intp), v[inside].astype(np.intp)
    pixel = vi * w + ui  # flat indices: one gather instead of a 2D fancy index
    d = obs.depth.reshape(-1)[pixel]
    counted = (d > 0) & (d >= zf - cfg.tolerance)
    explained = counted & (np.abs(d - zf) <= cfg.tolerance) & obs.mask.reshape(-1)[pixel]
    n_counted = np.bincount(hyp[counted], minlength=H)
    n_explained = np.bincount(hyp[explained], minlength=H)
    silhouette = np.where(n_counted > 0, n_explained / np.maximum(n_counted, 1), 0.0)
    colour = np.zeros(H)
    fine = np.zeros(H)
    enough = n_explained >= cfg.min_samples
    if enough.any():
        keep = explained & enough[hyp]
        he, se, pe = hyp[keep], sample[keep], pixel[keep]
        colour = np.where(enough, _grouped_ncc(he, model.colours[se], obs.colours_at(pe), H), 0.0)
        oy, ox = obs.detail_origin
        dh, dw = obs.detail.shape[:2]
        # Explained samples lie in the mask, inside the detail crop; clipped for safety.
        dy = np.clip(vi[keep] - oy, 0, dh - 1)
        dx = np.clip(ui[keep] - ox, 0, dw - 1)
        seen_fine = obs.detail.reshape(-1, 3)[dy * dw + dx]
        fine = np.where(enough, _grouped_ncc(he, model.detail[se], seen_fine, H), 0.0)
    fitness = _fitness_many(obs.points, Rs, ts, cfg.inlier, nearest or model.tree)
    total = (
        cfg.colour_weight * colour
        + cfg.fine_weight * fine
        + cfg.silhouette_weight * silhouette
        + cfg.fitness_weight * fitness
    )
    return [
        Score(
            float(total[k]),
            float(colour[k]),
            float(silhouette[k]),
            float(fitness[k]),
            float(fine[k]),
        )
        for k in range(H)
    ]
