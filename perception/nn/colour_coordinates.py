"""The colour encoder alone, asked for each pixel's model coordinates: W-PoseNet's PSPNet with a
1x1 head, no geometry. A diagnostic (can colour alone place a box's pixels on its faces?) and a
way to pretrain the colour encoder on this project's images before W-PoseNet's training
(`perception.train --model colour_coordinates`, then `--init-colour RUN/best.pt`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import torch
from torch import nn

from perception.nn.encoder import EncoderConfig
from perception.nn.pointwise import shared_mlp
from perception.nn.resnet_psp import PSPNet


@dataclass(frozen=True)
class ColourCoordinatesConfig:
    n_objects: int
    encoder: EncoderConfig = field(default_factory=EncoderConfig)


class ColourCoordinates(nn.Module):
    architecture = "colour_coordinates"

    def __init__(self, cfg: ColourCoordinatesConfig):
        super().__init__()
        self.cfg = cfg
        self.cnn = PSPNet(cfg.encoder.width, cfg.encoder.d_rgb)  # named as in PixelEncoder
        self.head = nn.Sequential(
            nn.Conv1d(cfg.encoder.d_rgb, 64, 1),
            nn.ReLU(inplace=True),
            nn.Conv1d(64, 3 * cfg.n_objects, 1),
        )

    def forward(self, rgb, points, choose, obj):
        """Model coordinates (B, N, 3) of the chosen pixels, in metres; `points` is unused (the
        signature is the estimators')."""
        emb = self.cnn(rgb, choose)  # (B, N, d_rgb)
        b, n, _ = emb.shape
        sel = torch.arange(b, device=emb.device)
        # Coordinates in units of 10 cm, as the geometry input is scaled.
        out = shared_mlp(emb, self.head).view(b, n, -1, 3)[sel, :, obj]
        return out * self.cfg.encoder.point_scale


def colour_encoder_state(ckpt: dict) -> dict[str, torch.Tensor]:
    """The PSPNet weights of a colour_coordinates checkpoint, named as W-PoseNet's encoder
    holds them (`encoder.cnn.*`)."""
    return {f"encoder.{k}": v for k, v in ckpt["model"].items() if k.startswith("cnn.")}
