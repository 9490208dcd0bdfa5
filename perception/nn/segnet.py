"""A light semantic segmentation network: background plus one class per object, in plain torch.

A small U-Net: four stride-2 stages of depthwise-separable residual blocks and a
decoder with skip connections. It runs at half resolution (320x240 for a
640x480 camera) and its logits are upsampled to the full image. With `depth`, the
depth image is a fourth input channel: it gives the objects' metric size, which
tells apart objects that differ in nothing else (the two clamps).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn


@dataclass(frozen=True)
class SegNetConfig:
    n_classes: int  # background + objects
    widths: tuple[int, ...] = (24, 48, 96, 160)
    input_scale: float = 0.5  # the network sees the image at this scale
    depth: bool = False  # depth in metres as a fourth input channel
    # Labels and depth resampled to the network's size centred on each pixel's footprint
    # (`data.labels_to_network`); False: at its top-left camera pixel, as networks trained
    # before this field were, whose maps `LearnedMasks` then shifts back by half a pixel.
    centred: bool = True

    @classmethod
    def from_dict(cls, d: dict) -> SegNetConfig:
        """From a checkpoint's config; fields it predates take their defaults, except
        `centred`, which such checkpoints were not. The fine and sub-pixel heads were measured
        and not shipped (docs/segmentation.md); a checkpoint that used one is refused."""
        d = dict(d)
        used = [k for k in ("fine_head", "subpixel_head") if d.pop(k, False)]
        if used:
            raise ValueError(
                f"this checkpoint uses {used[0]}, an experimental head this version no longer "
                "builds; retrain without it"
            )
        return cls(
            **{
                **d,
                "widths": tuple(d.get("widths", cls.widths)),
                "centred": d.get("centred", False),
            }
        )


def _conv(cin: int, cout: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride, 1, bias=False), nn.BatchNorm2d(cout), nn.ReLU(inplace=True)
    )


class SeparableBlock(nn.Module):
    def __init__(self, c: int):
        super().__init__()
        self.dw = nn.Conv2d(c, c, 3, 1, 1, groups=c, bias=False)
        self.pw = nn.Conv2d(c, c, 1, bias=False)
        self.bn = nn.BatchNorm2d(c)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.relu(x + self.bn(self.pw(self.dw(x))))


class SegNet(nn.Module):
    architecture = "segnet"

    def __init__(self, cfg: SegNetConfig):
        super().__init__()
        self.cfg = cfg
        w = cfg.widths
        self.stem = _conv(4 if cfg.depth else 3, w[0], 2)  # 1/2 of the network's input
        self.down = nn.ModuleList()
        for a, b in zip(w[:-1], w[1:], strict=True):
            self.down.append(nn.Sequential(_conv(a, b, 2), SeparableBlock(b), SeparableBlock(b)))
        self.up = nn.ModuleList()
        for a, b in zip(w[::-1][:-1], w[::-1][1:], strict=True):
            self.up.append(nn.Sequential(_conv(a + b, b), SeparableBlock(b)))
        self.head = nn.Conv2d(w[0], cfg.n_classes, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """(B, 3 or 4, H, W) normalised image (and depth) at the network's scale -> logits at
        the same size."""
        size = x.shape[-2:]
        skips = [self.stem(x)]
        for stage in self.down:
            skips.append(stage(skips[-1]))
        y = skips.pop()
        for stage in self.up:
            skip = skips.pop()
            y = F.interpolate(y, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            y = stage(torch.cat([y, skip], dim=1))
        return F.interpolate(self.head(y), size=size, mode="bilinear", align_corners=False)
