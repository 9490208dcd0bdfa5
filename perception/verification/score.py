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
    """What the camera saw of one object: the image (0..1), depth (metres, 0 where missing),
    the object's mask, K, and its observed points in the camera frame."""

    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    K: np.ndarray
    points: np.ndarray
    detail: np.ndarray  # the image less its Gaussian blur (sigma 8 px) around the object
    detail_origin: tuple[int, int]  # (row, column) of detail's first pixel in the image

    @classmethod
    def from_frame(
        cls, rgb: np.ndarray, depth: np.ndarray, mask: np.ndarray, K: np.ndarray, points: int = 400
    ) -> Observation:
        """At most `points` observed points, drawn uniformly (seeded) from the mask's pixels
        with depth: enough to fix a rigid pose."""
        depth = np.where(np.isfinite(depth), depth, 0.0)  # NaN or infinite: missing
        vs, us = np.nonzero(mask & (depth > 0))
        image = rgb.astype(np.float32) / 255.0
        detail, origin = _detail(image, mask)
        keep = np.random.default_rng(0).permutation(len(vs))[:points]
        vs, us = vs[keep], us[keep]
        z = depth[vs, us].astype(np.float64)
        pts = np.stack([(us - K[0, 2]) / K[0, 0] * z, (vs - K[1, 2]) / K[1, 1] * z, z], 1)
        return cls(image, depth, mask.astype(bool), K, pts, detail, origin)


def _detail(image: np.ndarray, mask: np.ndarray, sigma: float = 8.0, pad: int = 24):
    """The image less its Gaussian blur, over the mask's box grown by `pad` pixels: fine
    print without the shading across a curved surface."""
    ys, xs = np.nonzero(mask)
    if len(ys) == 0:
        return np.zeros((1, 1, 3), np.float32), (0, 0)
    y0, x0 = max(0, ys.min() - pad), max(0, xs.min() - pad)
    y1, x1 = min(image.shape[0], ys.max() + pad + 1), min(image.shape[1], xs.max() + pad + 1)
    crop = image[y0:y1, x0:x1]
    return crop - cv2.GaussianBlur(crop, (0, 0), sigma), (int(y0), int(x0))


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
        seen = obs.rgb[vi[explained], ui[explained]]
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


def _masked_ncc(a: np.ndarray, b: np.ndarray, m: np.ndarray) -> np.ndarray:
    """`ncc` of each hypothesis' masked rows: a (M, 3) model colours shared by all, b (H, M, 3)
    the image's, m (H, M) bool -> (H,). One pass of sums (float64) instead of centring."""
    w = m.astype(np.float64)
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    n = np.maximum(w.sum(axis=1), 1.0)[:, None]
    sa, saa = w @ a, w @ (a * a)
    wb = b * w[..., None]
    sb, sbb, sab = wb.sum(axis=1), (wb * b).sum(axis=1), np.einsum("hmc,mc->hc", wb, a)
    cov = sab - sa * sb / n
    den = np.sqrt(np.maximum(saa - sa * sa / n, 0) * np.maximum(sbb - sb * sb / n, 0))
    ok = den > 1e-9
    corr = np.where(ok, cov / np.where(ok, den, 1.0), 0.0)
    count = ok.sum(axis=1)
    return np.where(count > 0, corr.sum(axis=1) / np.maximum(count, 1), 0.0)


def score_many(
    model: TexturedModel,
    obs: Observation,
    Rs: np.ndarray,
    ts: np.ndarray,
    cfg: ScoreConfig,
    nearest=None,
) -> list[Score]:
    """`score` of H hypotheses (H, 3, 3), (H, 3) at once: the same numbers, computed over
    (H, M) arrays instead of H calls (verification scores dozens per object)."""
    Rs, ts = np.asarray(Rs, dtype=np.float64), np.asarray(ts, dtype=np.float64)
    if len(Rs) == 0:
        return []
    RT = Rs.transpose(0, 2, 1)
    p = model.points @ RT + ts[:, None]  # (H, M, 3); matmul, not einsum: 20x faster here
    facing = ((model.normals @ RT) * p).sum(axis=2) < 0
    z = p[..., 2]
    K = obs.K
    h, w = obs.depth.shape
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.rint(K[0, 0] * p[..., 0] / z + K[0, 2])
        v = np.rint(K[1, 1] * p[..., 1] / z + K[1, 2])
        inside = facing & (z > 0) & (u >= 0) & (u < w) & (v >= 0) & (v < h)
    ui = np.where(inside, u, 0).astype(np.intp)
    vi = np.where(inside, v, 0).astype(np.intp)
    pixel = vi * w + ui  # flat indices: one gather instead of a 2D fancy index
    d = obs.depth.reshape(-1)[pixel]
    counted = inside & (d > 0) & (d >= z - cfg.tolerance)
    explained = counted & (np.abs(d - z) <= cfg.tolerance) & obs.mask.reshape(-1)[pixel]
    n_counted, n_explained = counted.sum(axis=1), explained.sum(axis=1)
    silhouette = np.where(n_counted > 0, n_explained / np.maximum(n_counted, 1), 0.0)
    enough = n_explained >= cfg.min_samples
    colour = np.zeros(len(Rs))
    fine = np.zeros(len(Rs))
    if enough.any():
        e = explained[enough]
        seen = obs.rgb.reshape(-1, 3)[pixel[enough]]
        colour[enough] = _masked_ncc(model.colours, seen, e)
        oy, ox = obs.detail_origin
        dh, dw = obs.detail.shape[:2]
        # Explained samples lie in the mask, inside the detail crop; the rest are masked out.
        dy = np.clip(vi[enough] - oy, 0, dh - 1)
        dx = np.clip(ui[enough] - ox, 0, dw - 1)
        seen_fine = obs.detail.reshape(-1, 3)[dy * dw + dx]
        fine[enough] = _masked_ncc(model.detail, seen_fine, e)
    q = (obs.points[None] - ts[:, None]) @ Rs
    dist, _ = (nearest or model.tree).query(q.reshape(-1, 3))
    n_obs = len(obs.points)
    fitness = (
        (dist.reshape(len(Rs), n_obs) < cfg.inlier).mean(axis=1) if n_obs else np.zeros(len(Rs))
    )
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
        for k in range(len(Rs))
    ]
