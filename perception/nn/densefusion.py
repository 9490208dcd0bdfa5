"""DenseFusion's per-pixel pose network with confidence voting (Wang et al. 2019), on the same
pixel encoder as W-PoseNet: the baseline the paper compares against."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from perception.nn.encoder import EncoderConfig, PixelEncoder
from perception.nn.init import he_init_
from perception.nn.pointwise import shared_mlp


@dataclass(frozen=True)
class DenseFusionConfig:
    n_objects: int
    encoder: EncoderConfig = field(default_factory=EncoderConfig)
    d_global: int = 512  # DenseFusion uses 1024; halved with the encoder's width


class DenseFusion(nn.Module):
    architecture = "densefusion"

    def __init__(self, cfg: DenseFusionConfig):
        super().__init__()
        self.cfg = cfg
        self.encoder = PixelEncoder(cfg.encoder)
        c = self.encoder.out_channels
        self.global_mlp = nn.Sequential(
            nn.Conv1d(c, cfg.d_global // 2, 1),
            nn.ReLU(inplace=True),
            nn.Conv1d(cfg.d_global // 2, cfg.d_global, 1),
            nn.ReLU(inplace=True),
        )
        d_in = c + cfg.d_global
        n = cfg.n_objects

        def head(out: int) -> nn.Sequential:
            return nn.Sequential(
                nn.Conv1d(d_in, 320, 1),
                nn.ReLU(inplace=True),
                nn.Conv1d(320, 128, 1),
                nn.ReLU(inplace=True),
                nn.Conv1d(128, 64, 1),
                nn.ReLU(inplace=True),
                nn.Conv1d(64, out * n, 1),
            )

        self.quat, self.trans, self.conf = head(4), head(3), head(1)
        he_init_(self, skip=[self.encoder.cnn, self.quat[-1], self.trans[-1], self.conf[-1]])

    def forward(self, rgb, points, choose, obj, generator=None):
        """Per-pixel poses: quaternions (B, N, 4), translations (B, N, 3), confidences (B, N),
        and the colour features (B, d_rgb, N)."""
        centre = points.mean(dim=1, keepdim=True)
        local = points - centre
        feat, emb = self.encoder(rgb, local, choose)  # (B, N, C), channels-last
        b, n, _ = feat.shape
        glob = shared_mlp(feat, self.global_mlp).mean(dim=1, keepdim=True).expand(-1, n, -1)
        x = torch.cat([feat, glob], dim=2)
        sel = torch.arange(b, device=x.device)
        quat = shared_mlp(x, self.quat).view(b, n, -1, 4)[sel, :, obj]
        # Each pixel predicts the object's origin as an offset from its own 3D point.
        trans = shared_mlp(x, self.trans).view(b, n, -1, 3)[sel, :, obj] + points
        conf = torch.sigmoid(shared_mlp(x, self.conf).view(b, n, -1)[sel, :, obj])
        return quat, trans, conf, emb

    @staticmethod
    def vote(quat: torch.Tensor, trans: torch.Tensor, conf: torch.Tensor):
        """The most confident pixel's pose: (B, 4), (B, 3), (B,) score."""
        best = conf.argmax(dim=1)
        sel = torch.arange(quat.shape[0], device=quat.device)
        return quat[sel, best], trans[sel, best], conf[sel, best]
