"""Edge-aware refinement of class maps: the fast guided filter with the colour image as the guide,
so that mask outlines follow the image's edges at the camera's resolution instead of the
network's coarse logits (thin objects such as the scissors lose most to the coarse ones).

The guided filter (He, Sun and Tang, ECCV 2010) models the output q as a local linear function
of the guide I (3 colour channels) in every window w_k of radius r:

    a_k = (Sigma_k + eps U)^-1 (mean_k(I p) - mu_k mean_k(p)),   b_k = mean_k(p) - a_k . mu_k
    q_i = mean_k(a)_i . I_i + mean_k(b)_i

with mu_k, Sigma_k the guide's mean and 3x3 covariance in the window, p one class's probability,
U the identity. The fast variant (He and Sun, arXiv 1505.00996) computes a and b on a
subsampled image and only evaluates q at full resolution.
"""

from __future__ import annotations

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from perception.segmentation.guided_settings import GuidedRefinement


def box_mean(x: np.ndarray, r: int) -> np.ndarray:
    """(h, w[, channels]) float32 -> the mean over each (2r+1)^2 window, over the pixels inside
    the image (OpenCV's box sums, divided by the window's count inside)."""
    k = (2 * r + 1, 2 * r + 1)
    total = cv2.boxFilter(x, -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT)
    inside = cv2.boxFilter(
        np.ones(x.shape[:2], x.dtype), -1, k, normalize=False, borderType=cv2.BORDER_CONSTANT
    )
    return total / (inside if x.ndim == 2 else inside[..., None])


def _box_max(x: torch.Tensor, r: int) -> torch.Tensor:
    k = 2 * r + 1
    return F.max_pool2d(F.max_pool2d(x, (1, k), 1, (0, r)), (k, 1), 1, (r, 0))


def near_change(labels: torch.Tensor, r: int) -> torch.Tensor:
    """(h, w) integer labels -> bool (h, w): some label in the (2r+1)^2 window differs."""
    x = labels[None, None].float()
    return (_box_max(x, r) != -_box_max(-x, r))[0, 0]


def coefficients(
    guide: np.ndarray, p: np.ndarray, r: int, eps: float
) -> tuple[np.ndarray, np.ndarray]:
    """guide (h, w, 3), p (h, w, C), float32 -> the window-averaged a (h, w, 3, C) and
    b (h, w, C)."""
    h, w, c = p.shape
    pairs = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))
    products = np.stack([guide[..., i] * guide[..., j] for i, j in pairs], -1)
    ip = (guide[..., :, None] * p[..., None, :]).reshape(h, w, 3 * c)
    m = box_mean(np.concatenate([guide, products, p, ip], -1), r)
    mu, mp = m[..., :3], m[..., 9 : 9 + c]
    cov = m[..., 9 + c :].reshape(h, w, 3, c) - mu[..., :, None] * mp[..., None, :]
    sigma = (m[..., 3 + k] - mu[..., i] * mu[..., j] for k, (i, j) in enumerate(pairs))
    s00, s01, s02, s11, s12, s22 = sigma
    s00, s11, s22 = s00 + eps, s11 + eps, s22 + eps
    # (Sigma + eps U)^-1 by its adjugate: symmetric, positive definite, 3x3 at every pixel.
    i00, i01, i02 = s11 * s22 - s12 * s12, s02 * s12 - s01 * s22, s01 * s12 - s02 * s11
    i11, i12, i22 = s00 * s22 - s02 * s02, s01 * s02 - s00 * s12, s00 * s11 - s01 * s01
    det = s00 * i00 + s01 * i01 + s02 * i02
    inverse = (
        np.stack(
            [np.stack(row, -1) for row in ((i00, i01, i02), (i01, i11, i12), (i02, i12, i22))], -2
        )
        / det[..., None, None]
    )
    a = inverse @ cov  # (h, w, 3, C); matmul, not einsum: 10x faster here
    b = mp - np.einsum("hwi,hwic->hwc", mu, a)
    ab = box_mean(np.concatenate([a.reshape(h, w, 3 * c), b], -1), r)
    return ab[..., : 3 * c].reshape(h, w, 3, c), ab[..., 3 * c :]


def refine_labels(p: torch.Tensor, image: np.ndarray, cfg: GuidedRefinement) -> torch.Tensor:
    """Class probabilities p (C, h, w) at 1/cfg.subsample of the image's resolution and the
    colour image (H, W, 3) uint8 -> labels (H, W) on p's device, indices into p's classes.

    A window whose probabilities are all one class's keeps that class, so q is evaluated only
    within 2r (coarse) pixels of a change of label; elsewhere the label is the coarse one.
    Only the classes the coarse map shows are filtered: the cost grows with their number."""
    size = image.shape[:2]
    r = max(1, round(cfg.radius / cfg.subsample))
    coarse = p.max(dim=0).indices  # not argmax(0): 10x slower over the leading dim on CPU
    present = torch.nonzero(torch.bincount(coarse.flatten(), minlength=1)).flatten()
    p = p[present]
    labels = F.interpolate(coarse[None, None].float(), size=size, mode="nearest")[0, 0].long()
    mixed = near_change(coarse, 2 * r)
    band = F.interpolate(mixed[None, None].float(), size=size, mode="nearest")[0, 0] > 0
    v, u = torch.nonzero(band, as_tuple=True)
    if len(v) == 0:
        return labels
    # Area averaging, as the fast guided filter subsamples; in OpenCV, on the 8-bit image: a
    # float copy of the whole image would cost more than the filter.
    small = cv2.resize(image, (p.shape[2], p.shape[1]), interpolation=cv2.INTER_AREA)
    guide = small.astype(np.float32) / 255.0
    # On the CPU, in OpenCV: a few maps of the coarse size, where torch's per-op cost dominates.
    a, b = coefficients(guide, p.permute(1, 2, 0).float().cpu().numpy(), r, cfg.eps)
    # Pixel centres in grid_sample's coordinates (align_corners=False): the coarse maps cover
    # the same extent as the image, so sampling them there is the bilinear upsampling.
    grid = torch.stack([(2 * u + 1) / size[1] - 1, (2 * v + 1) / size[0] - 1], -1)
    h, w = p.shape[1:]
    coarse_ab = torch.from_numpy(np.concatenate([a.reshape(h, w, -1), b], -1)).permute(2, 0, 1)
    coarse_ab = coarse_ab.to(p.device, p.dtype)[None]
    ab = F.grid_sample(coarse_ab, grid[None, None].to(p.dtype), align_corners=False)[0, :, 0]
    colour = torch.from_numpy(image).to(p.device)[v, u].to(p.dtype).T / 255.0  # (3, M)
    c = p.shape[0]
    q = (ab[: 3 * c].reshape(3, c, -1) * colour[:, None]).sum(0) + ab[3 * c :]
    labels[v, u] = present[q.max(dim=0).indices]
    return labels
