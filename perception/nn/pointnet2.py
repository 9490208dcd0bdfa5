"""PointNet++ building blocks in plain torch: farthest point sampling, k-NN grouping, set
abstraction and feature propagation (Qi et al. 2017), with no CUDA extension.

Set abstraction applies its first shared layer to every point before grouping
(W [f_j, x_j - x_i] = (W_f f_j + W_x x_j) - W_x x_i), which is exact and cuts
the cost of gathering grouped features several times on a CPU.
"""

from __future__ import annotations

import torch
from torch import nn


def farthest_point_sample(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """(B, N, 3) -> (B, npoint) indices; starts at point 0, so the result is deterministic."""
    b, n, _ = xyz.shape
    if npoint > n:
        raise ValueError(f"cannot sample {npoint} of {n} points")
    idx = torch.zeros(b, npoint, dtype=torch.long, device=xyz.device)
    dist = torch.full((b, n), float("inf"), device=xyz.device, dtype=xyz.dtype)
    farthest = torch.zeros(b, dtype=torch.long, device=xyz.device)
    batch = torch.arange(b, device=xyz.device)
    for i in range(npoint):
        idx[:, i] = farthest
        centre = xyz[batch, farthest].unsqueeze(1)
        dist = torch.minimum(dist, ((xyz - centre) ** 2).sum(-1))
        farthest = dist.argmax(-1)
    return idx


def knn(query: torch.Tensor, ref: torch.Tensor, k: int) -> torch.Tensor:
    """(B, S, 3), (B, N, 3) -> (B, S, k) indices of the k nearest `ref` points, in fp32."""
    d = torch.cdist(query.float(), ref.float())
    return d.topk(k, dim=-1, largest=False).indices


def gather(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """points (B, N, C), idx (B, ...) -> (B, ..., C)."""
    b = points.shape[0]
    flat = idx.reshape(b, -1)
    out = torch.gather(points, 1, flat.unsqueeze(-1).expand(-1, -1, points.shape[-1]))
    return out.reshape(*idx.shape, points.shape[-1])


class SetAbstraction(nn.Module):
    def __init__(self, npoint: int, k: int, cin: int, mlp: tuple[int, ...]):
        super().__init__()
        self.npoint, self.k = npoint, k
        self.first_f = nn.Conv1d(cin, mlp[0], 1)
        self.first_x = nn.Conv1d(3, mlp[0], 1, bias=False)
        layers: list[nn.Module] = []
        for a, b in zip(mlp[:-1], mlp[1:], strict=True):
            layers += [nn.Conv2d(a, b, 1), nn.ReLU(inplace=True)]
        self.rest = nn.Sequential(*layers)

    def forward(self, xyz: torch.Tensor, feat: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """xyz (B, N, 3), feat (B, C, N) -> centroids (B, S, 3), features (B, C', S)."""
        centres_idx = farthest_point_sample(xyz.detach(), self.npoint)
        centres = gather(xyz, centres_idx)
        neigh = knn(centres.detach(), xyz.detach(), self.k)  # (B, S, k)
        per_point = self.first_f(feat) + self.first_x(xyz.transpose(1, 2))  # (B, C0, N)
        grouped = gather(per_point.transpose(1, 2), neigh)  # (B, S, k, C0)
        centre_term = self.first_x(centres.transpose(1, 2)).transpose(1, 2)  # (B, S, C0)
        h = torch.relu(grouped - centre_term.unsqueeze(2)).permute(0, 3, 1, 2)  # (B, C0, S, k)
        return centres, self.rest(h).max(dim=-1).values


class FeaturePropagation(nn.Module):
    def __init__(self, cin: int, mlp: tuple[int, ...]):
        super().__init__()
        layers: list[nn.Module] = []
        for a, b in zip((cin, *mlp[:-1]), mlp, strict=True):
            layers += [nn.Conv1d(a, b, 1), nn.ReLU(inplace=True)]
        self.mlp = nn.Sequential(*layers)

    def forward(self, xyz_fine, xyz_coarse, feat_fine, feat_coarse) -> torch.Tensor:
        """Interpolate coarse features onto fine points (inverse distance, 3 neighbours)."""
        idx = knn(xyz_fine.detach(), xyz_coarse.detach(), 3)  # (B, N, 3)
        near = gather(xyz_coarse, idx)  # (B, N, 3, 3)
        d = ((near - xyz_fine.unsqueeze(2)) ** 2).sum(-1).clamp_min(1e-10)
        w = (1.0 / d) / (1.0 / d).sum(-1, keepdim=True)  # (B, N, 3)
        interp = (gather(feat_coarse.transpose(1, 2), idx) * w.unsqueeze(-1)).sum(2)
        return self.mlp(torch.cat([interp.transpose(1, 2), feat_fine], dim=1))
