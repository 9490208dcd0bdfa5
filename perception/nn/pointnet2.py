"""PointNet++ building blocks in plain torch: farthest point sampling, k-NN grouping, set
abstraction and feature propagation (Qi et al. 2017), with no CUDA extension.

Features are channels-last, (B, N, C), and the shared layers matrix products over them
(`perception.nn.pointwise`). Set abstraction applies its first shared layer to every point
before grouping (W [f_j, x_j - x_i] = (W_f f_j + W_x x_j) - W_x x_i), which is exact and cuts
the cost of gathering grouped features several times on a CPU.
"""

from __future__ import annotations

import torch
from torch import nn

from perception.nn.pointwise import max_over_points, pointwise, shared_mlp


def farthest_point_sample(xyz: torch.Tensor, npoint: int) -> torch.Tensor:
    """(B, N, 3) -> (B, npoint) indices; starts at point 0, so the result is deterministic."""
    b, n, _ = xyz.shape
    if npoint > n:
        raise ValueError(f"cannot sample {npoint} of {n} points")
    flat = xyz.reshape(b * n, 3)
    offset = torch.arange(b, device=xyz.device) * n
    dist = torch.full((b, n), float("inf"), device=xyz.device, dtype=xyz.dtype)
    farthest = torch.zeros(b, dtype=torch.long, device=xyz.device)
    chosen = []
    for _ in range(npoint):  # few operators a turn: the loop's cost is their overhead
        chosen.append(farthest)
        diff = xyz - flat.index_select(0, farthest + offset).unsqueeze(1)
        torch.minimum(dist, diff.mul_(diff).sum(-1), out=dist)
        farthest = dist.argmax(-1)
    return torch.stack(chosen, 1)


def knn(query: torch.Tensor, ref: torch.Tensor, k: int) -> torch.Tensor:
    """(B, S, 3), (B, N, 3) -> (B, S, k) indices of the k nearest `ref` points, in fp32."""
    d = torch.cdist(query.float(), ref.float())
    return d.topk(k, dim=-1, largest=False).indices


def gather(points: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """points (B, N, C), idx (B, ...) -> (B, ..., C).

    Rows of the flattened batch by `index_select`: four times `torch.gather`'s speed with its
    index expanded over the channels, and its backward an `index_add` rather than a scatter.
    """
    b, n, c = points.shape
    flat = idx.reshape(b, -1) + n * torch.arange(b, device=idx.device).unsqueeze(1)
    return points.reshape(b * n, c).index_select(0, flat.reshape(-1)).view(*idx.shape, c)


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
        """xyz (B, N, 3), feat (B, N, C) -> centroids (B, S, 3), features (B, S, C')."""
        centres_idx = farthest_point_sample(xyz.detach(), self.npoint)
        centres = gather(xyz, centres_idx)
        neigh = knn(centres.detach(), xyz.detach(), self.k)  # (B, S, k)
        per_point = pointwise(feat, self.first_f) + pointwise(xyz, self.first_x)  # (B, N, C0)
        grouped = gather(per_point, neigh)  # (B, S, k, C0)
        h = torch.relu(grouped - pointwise(centres, self.first_x).unsqueeze(2))
        return centres, max_over_points(shared_mlp(h, self.rest))


class FeaturePropagation(nn.Module):
    def __init__(self, cin: int, mlp: tuple[int, ...]):
        super().__init__()
        layers: list[nn.Module] = []
        for a, b in zip((cin, *mlp[:-1]), mlp, strict=True):
            layers += [nn.Conv1d(a, b, 1), nn.ReLU(inplace=True)]
        self.mlp = nn.Sequential(*layers)

    def forward(self, xyz_fine, xyz_coarse, feat_fine, feat_coarse) -> torch.Tensor:
        """Interpolate coarse features (B, S, C) onto fine points (inverse distance, 3
        neighbours), joined to the fine points' own (B, N, C'): (B, N, C_out)."""
        idx = knn(xyz_fine.detach(), xyz_coarse.detach(), 3)  # (B, N, 3)
        near = gather(xyz_coarse, idx)  # (B, N, 3, 3)
        d = ((near - xyz_fine.unsqueeze(2)) ** 2).sum(-1).clamp_min(1e-10)
        w = (1.0 / d) / (1.0 / d).sum(-1, keepdim=True)  # (B, N, 3)
        # The weights as a sparse (N, S) matrix held dense: one batched product interpolates
        # every channel, where gathering each neighbour's features cost several times more.
        weights = w.new_zeros(w.shape[0], w.shape[1], xyz_coarse.shape[1]).scatter_(2, idx, w)
        interp = torch.bmm(weights, feat_coarse)  # (B, N, C)
        return shared_mlp(torch.cat([interp, feat_fine], dim=2), self.mlp)
