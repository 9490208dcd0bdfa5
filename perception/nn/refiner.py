"""DenseFusion's iterative refinement network: given the cloud moved into the current pose's
frame and the estimator's colour features, regress a residual pose; K iterations compose them."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from perception.nn.encoder import pixelwise_fusion
from perception.nn.init import he_init_
from perception.nn.pointwise import shared_mlp
from perception.nn.rotation import quaternion_to_matrix


@dataclass(frozen=True)
class RefinerConfig:
    n_objects: int
    d_rgb: int = 32
    d_global: int = 512  # DenseFusion uses 1024
    point_scale: float = 0.1  # metres per unit of the geometry input, as in the encoder


class Refiner(nn.Module):
    architecture = "refiner"

    def __init__(self, cfg: RefinerConfig):
        super().__init__()
        self.cfg = cfg
        self.geo1, self.col1 = nn.Conv1d(3, 64, 1), nn.Conv1d(cfg.d_rgb, 64, 1)
        self.geo2, self.col2 = nn.Conv1d(64, 128, 1), nn.Conv1d(64, 128, 1)
        self.glob = nn.Sequential(
            nn.Conv1d(384, cfg.d_global // 2, 1),
            nn.ReLU(inplace=True),
            nn.Conv1d(cfg.d_global // 2, cfg.d_global, 1),
            nn.ReLU(inplace=True),
        )
        self.head = nn.Sequential(
            nn.Linear(cfg.d_global, 256),
            nn.ReLU(inplace=True),
            nn.Linear(256, 128),
            nn.ReLU(inplace=True),
        )
        self.quat = nn.Linear(128, 4 * cfg.n_objects)
        self.trans = nn.Linear(128, 3 * cfg.n_objects)
        he_init_(self, skip=[self.quat, self.trans])
        nn.init.zeros_(self.trans.weight)  # start as the identity: no correction
        nn.init.zeros_(self.trans.bias)
        nn.init.zeros_(self.quat.weight)
        nn.init.zeros_(self.quat.bias)
        with torch.no_grad():
            self.quat.bias.view(-1, 4)[:, 0] = 1.0

    def step(self, points_local: torch.Tensor, emb: torch.Tensor, obj: torch.Tensor):
        """Points (B, N, 3) in the current estimate's frame -> residual R (B, 3, 3), t (B, 3)."""
        # emb back to channels-last, as the encoder made it
        fused = pixelwise_fusion(self, points_local / self.cfg.point_scale, emb.transpose(1, 2))
        f = shared_mlp(fused, self.glob).mean(dim=1)
        h = self.head(f)
        b = h.shape[0]
        sel = torch.arange(b, device=h.device)
        q = self.quat(h).view(b, -1, 4)[sel, obj]
        t = self.trans(h).view(b, -1, 3)[sel, obj]
        return quaternion_to_matrix(q), t

    def forward(self, points, emb, obj, R, t, iterations: int = 2):
        """Refine (R, t), model to camera, `iterations` times; returns the pose after each."""
        poses = []
        for _ in range(iterations):
            local = torch.einsum("bij,bni->bnj", R, points - t.unsqueeze(1))  # (p - t) R
            dR, dt = self.step(local, emb, obj)
            # The residual lives in the current model frame: new = current o residual.
            t = t + torch.einsum("bij,bj->bi", R, dt)
            R = R @ dR
            poses.append((R, t))
        return poses
