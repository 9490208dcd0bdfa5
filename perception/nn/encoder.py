"""Per-pixel features of one object crop: CNN colour features at the chosen pixels, PointNet
geometry features of their 3D points, and their pixel-wise fusion (DenseFusion, Sec. III-A)."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import nn

from perception.nn.pointwise import pointwise
from perception.nn.resnet_psp import PSPNet


@dataclass(frozen=True)
class EncoderConfig:
    width: float = 0.5  # ResNet-18 width multiplier
    d_rgb: int = 32  # per-pixel colour feature
    d_point: int = 64  # per-modality feature after the first shared layer
    crop: int = 96
    n_points: int = 500
    # Metres per unit of the geometry input: the point layers learn orientation from
    # unit-scale coordinates in a few hundred steps, and barely at all from raw metres.
    point_scale: float = 0.1


class PixelEncoder(nn.Module):
    def __init__(self, cfg: EncoderConfig):
        super().__init__()
        self.cfg = cfg
        self.cnn = PSPNet(cfg.width, cfg.d_rgb)
        d = cfg.d_point
        self.geo1 = nn.Conv1d(3, d, 1)
        self.col1 = nn.Conv1d(cfg.d_rgb, d, 1)
        self.geo2 = nn.Conv1d(d, 2 * d, 1)
        self.col2 = nn.Conv1d(d, 2 * d, 1)
        self.out_channels = 6 * d  # [geo1, col1] and [geo2, col2] concatenated

    def forward(self, rgb: torch.Tensor, points: torch.Tensor, choose: torch.Tensor):
        """rgb (B, 3, H, W), points (B, N, 3) centred on their mean, choose (B, N) pixel indices.

        Returns per-point fused features (B, N, 6 d), channels-last, and the colour features
        (B, d_rgb, N), which the refiner reuses.
        """
        emb = self.cnn(rgb, choose)  # (B, N, d_rgb)
        return pixelwise_fusion(self, points / self.cfg.point_scale, emb), emb.transpose(1, 2)


def pixelwise_fusion(layers: nn.Module, geometry: torch.Tensor, colour: torch.Tensor):
    """DenseFusion's fusion of each point's geometry (B, N, 3) and colour (B, N, d_rgb) through
    two layers each (`layers.geo1`, `.geo2`, `.col1`, `.col2`): (B, N, 6 d), both layers' outputs
    of both modalities, concatenated."""
    g1 = torch.relu(pointwise(geometry, layers.geo1))
    c1 = torch.relu(pointwise(colour, layers.col1))
    g2, c2 = torch.relu(pointwise(g1, layers.geo2)), torch.relu(pointwise(c1, layers.col2))
    return torch.cat([g1, c1, g2, c2], dim=2)
