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

import argparse
from dataclasses import dataclass

import cv2
import numpy as np
import torch
import torch.nn.functional as F


@dataclass(frozen=True)
class GuidedRefinement:
    """Settings of the guided filter, chosen on the validation split (README, segmentation)."""

    radius: int = 8  # window radius in camera pixels
    # Regularisation in squared colour units (colour in 0..1): larger follows the image's edges
    # less and smooths more. The rendered images' edges are crisp; a camera's noise and blur
    # would ask for a larger value.
    eps: float = 1e-4
    subsample: int = 4  # a and b computed at 1/subsample of the camera's resolution

    def __post_init__(self):
        if self.radius < self.subsample or self.subsample < 1 or self.eps <= 0:
            raise ValueError(
                f"GuidedRefinement needs radius >= subsample >= 1 and eps > 0, got {self}"
            )

    @property
    def key(self) -> str:
        """Identifies the masks it gives, for caches."""
        return f"gf{self.radius}-{self.eps:g}-{self.subsample}"


DEFAULT = GuidedRefinement()  # what LearnedMasks uses unless told otherwise (frozen: shareable)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The refinement's command-line options, for the tools that read masks."""
    p.add_argument(
        "--no-guided-filter",
        action="store_true",
        help="the network's upsampled map, its outlines not refined",
    )
    p.add_argument("--guided-radius", type=int, default=DEFAULT.radius, help="camera pixels")
    p.add_argument("--guided-eps", type=float, default=DEFAULT.eps)


def from_arguments(args: argparse.Namespace) -> GuidedRefinement | None:
    return None if args.no_guided_filter else GuidedRefinement(args.guided_radius, args.guided_eps)


def box_mean(x: torch.Tensor, r: int) -> torch.Tensor:
    """(N, C, h, w) -> the mean over each (2r+1)^2 window, over the pixels inside the image;
    one 1D pass per axis by differences of cumulative sums (the count inside is a product of
    the axes' counts), whose cost does not grow with r."""
    for dim in (-1, -2):
        n = x.shape[dim]
        # c[j] = sum of x[:j], extended by r constant values each side: window i is c[i + 2r + 1]
        # - c[i], clipped to the image at its ends.
        c = torch.cumsum(F.pad(x, (1, 0) if dim == -1 else (0, 0, 1, 0)), dim)
        c = F.pad(c, (r, r, 0, 0) if dim == -1 else (0, 0, r, r), mode="replicate")
        i = torch.arange(n, device=x.device)
        count = ((i + r + 1).clamp(max=n) - (i - r).clamp(min=0)).to(x.dtype)
        x = (c.narrow(dim, 2 * r + 1, n) - c.narrow(dim, 0, n)) / (
            count if dim == -1 else count[:, None]
        )
    return x


def _box_max(x: torch.Tensor, r: int) -> torch.Tensor:
    k = 2 * r + 1
    return F.max_pool2d(F.max_pool2d(x, (1, k), 1, (0, r)), (k, 1), 1, (r, 0))


def near_change(labels: torch.Tensor, r: int) -> torch.Tensor:
    """(h, w) integer labels -> bool (h, w): some label in the (2r+1)^2 window differs."""
    x = labels[None, None].float()
    return (_box_max(x, r) != -_box_max(-x, r))[0, 0]


_PAIRS = ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))


def coefficients(
    guide: torch.Tensor, p: torch.Tensor, r: int, eps: float
) -> tuple[torch.Tensor, torch.Tensor]:
    """guide (3, h, w), p (C, h, w) -> the window-averaged a (3, C, h, w) and b (C, h, w)."""
    c, (h, w) = p.shape[0], guide.shape[-2:]
    products = torch.stack([guide[i] * guide[j] for i, j in _PAIRS])
    ip = (guide[:, None] * p[None]).reshape(3 * c, h, w)
    m = box_mean(torch.cat([guide, products, p, ip])[None], r)[0]
    mu, mii, mp, mip = m[:3], m[3:9], m[9 : 9 + c], m[9 + c :].reshape(3, c, h, w)
    cov = mip - mu[:, None] * mp[None]
    sigma = torch.empty(h, w, 3, 3, dtype=guide.dtype, device=guide.device)
    for k, (i, j) in enumerate(_PAIRS):
        sigma[..., i, j] = sigma[..., j, i] = mii[k] - mu[i] * mu[j]
    sigma = sigma + eps * torch.eye(3, dtype=guide.dtype, device=guide.device)
    a = torch.linalg.solve(sigma, cov.permute(2, 3, 0, 1)).permute(2, 3, 0, 1)  # (3, C, h, w)
    b = mp - (a * mu[:, None]).sum(0)
    ab = box_mean(torch.cat([a.reshape(3 * c, h, w), b])[None], r)[0]
    return ab[: 3 * c].reshape(3, c, h, w), ab[3 * c :]


def refine_labels(p: torch.Tensor, image: np.ndarray, cfg: GuidedRefinement) -> torch.Tensor:
    """Class probabilities p (C, h, w) at 1/cfg.subsample of the image's resolution and the
    colour image (H, W, 3) uint8 -> labels (H, W) on p's device, indices into p's classes.

    A window whose probabilities are all one class's keeps that class, so q is evaluated only
    within 2r (coarse) pixels of a change of label; elsewhere the label is the coarse one."""
    size = image.shape[:2]
    r = max(1, round(cfg.radius / cfg.subsample))
    # Area averaging, as the fast guided filter subsamples; in OpenCV, on the 8-bit image: a
    # float copy of the whole image would cost more than the filter.
    small = cv2.resize(image, (p.shape[2], p.shape[1]), interpolation=cv2.INTER_AREA)
    guide = torch.from_numpy(small).to(p.device).permute(2, 0, 1).to(p.dtype) / 255.0
    a, b = coefficients(guide, p, r, cfg.eps)
    coarse = p.max(dim=0).indices  # not argmax(0): 10x slower over the leading dim on CPU
    labels = F.interpolate(coarse[None, None].float(), size=size, mode="nearest")[0, 0].long()
    mixed = near_change(coarse, 2 * r)
    band = F.interpolate(mixed[None, None].float(), size=size, mode="nearest")[0, 0] > 0
    v, u = torch.nonzero(band, as_tuple=True)
    if len(v) == 0:
        return labels
    # Pixel centres in grid_sample's coordinates (align_corners=False): the coarse maps cover
    # the same extent as the image, so sampling them there is the bilinear upsampling.
    grid = torch.stack([(2 * u + 1) / size[1] - 1, (2 * v + 1) / size[0] - 1], -1)
    coarse_ab = torch.cat([a.reshape(-1, *a.shape[-2:]), b])[None]
    ab = F.grid_sample(coarse_ab, grid[None, None].to(p.dtype), align_corners=False)[0, :, 0]
    colour = torch.from_numpy(image).to(p.device)[v, u].to(p.dtype).T / 255.0  # (3, M)
    c = p.shape[0]
    q = (ab[: 3 * c].reshape(3, c, -1) * colour[:, None]).sum(0) + ab[3 * c :]
    labels[v, u] = q.max(dim=0).indices
    return labels
