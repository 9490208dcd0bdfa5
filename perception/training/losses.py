"""Losses: the point-matching pose loss L_PR (ADD, or ADD-S for symmetric objects), the dense
correspondence loss L_DCM, DenseFusion's confidence-weighted loss; nearest neighbours in torch."""

from __future__ import annotations

import torch


def _nearest_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(..., N) distance from each point of a (..., N, 3) to its nearest in b (..., M, 3).

    The neighbour is found without gradient by the fast matrix-product distances, then its
    distance is computed exactly: the same value and gradient as min over exact distances
    (up to ties a tenth of a millimetre apart), at a fraction of the cost and memory."""
    with torch.no_grad():
        idx = torch.cdist(a.float(), b.float()).argmin(dim=-1)
    nearest = torch.gather(b, -2, idx.unsqueeze(-1).expand(*idx.shape, 3))
    return (a - nearest).norm(dim=-1)


def point_matching(
    R: torch.Tensor,
    t: torch.Tensor,
    model_points: torch.Tensor,
    target: torch.Tensor,
    symmetric: torch.Tensor,
) -> torch.Tensor:
    """Per-instance L_PR = mean_j || (R x_j + t) - target_j || (ADD), or for symmetric objects
    mean_j min_k || (R x_k + t) - target_j || (ADD-S).

    R (B, 3, 3), t (B, 3), model_points (B, M, 3), target (B, M, 3) = R_gt x + t_gt,
    symmetric (B,) bool. Returns (B,).
    """
    pred = model_points @ R.transpose(1, 2) + t.unsqueeze(1)
    add = (pred - target).norm(dim=-1).mean(dim=1)
    sym = symmetric.nonzero().squeeze(1)
    if sym.numel() == 0:
        return add
    # Distances only for the symmetric instances: the M x M matrix dominates the loss's cost.
    d = _nearest_distance(target[sym].float(), pred[sym].float()).mean(dim=1)
    return add.index_put((sym,), d.to(add.dtype))


def dcm(canonical_pred: torch.Tensor, canonical_gt: torch.Tensor) -> torch.Tensor:
    """L_DCM = mean_i || p_i - p_hat_i ||, per instance: (B,)."""
    return (canonical_pred - canonical_gt).norm(dim=-1).mean(dim=1)


def densefusion_confidence(
    R: torch.Tensor,
    t: torch.Tensor,
    conf: torch.Tensor,
    model_points: torch.Tensor,
    target: torch.Tensor,
    symmetric: torch.Tensor,
    w: float = 0.015,
    max_pixels: int = 64,
    generator: torch.Generator | None = None,
):
    """DenseFusion's loss mean_i (d_i c_i - w log c_i) over per-pixel poses.

    R (B, N, 3, 3), t (B, N, 3), conf (B, N). Per-pixel ADD-S is costly on a CPU
    (N x M x M distances), so the loss uses a random subset of `max_pixels` pixels.
    Returns the loss (B,) and the per-pixel distances of that subset (B, n).
    """
    b, n = conf.shape
    if n > max_pixels:
        idx = torch.randperm(n, generator=generator)[:max_pixels].to(conf.device)
        R, t, conf = R[:, idx], t[:, idx], conf[:, idx]
        n = max_pixels
    pred = torch.einsum("bmj,bnij->bnmi", model_points, R) + t.unsqueeze(2)  # (B, n, M, 3)
    tgt = target.unsqueeze(1)
    add = (pred - tgt).norm(dim=-1).mean(dim=2)  # (B, n)
    sym = symmetric.nonzero().squeeze(1)
    if sym.numel():
        s = len(sym)
        flat_pred = pred[sym].reshape(s * n, -1, 3)
        flat_tgt = tgt[sym].expand(-1, n, -1, -1).reshape(s * n, -1, 3)
        adds = _nearest_distance(flat_tgt.float(), flat_pred.float()).mean(dim=1).view(s, n)
        add = add.index_put((sym,), adds.to(add.dtype))
    loss = (add * conf - w * torch.log(conf.clamp_min(1e-6))).mean(dim=1)
    return loss, add
