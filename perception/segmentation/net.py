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
    # One more decoder stage, at the network's input resolution, so that the logits are not
    # upsampled from a quarter of the camera's: for objects a few pixels thin (scissors).
    fine_head: bool = False
    # The head predicts each stem pixel's 2x2 sub-pixels (pixel shuffle, as in DUC, Wang et
    # al. 2018): logits at the network's input resolution for the cost of a wider 1x1 conv.
    subpixel_head: bool = False
    # Labels and depth resampled to the network's size centred on each pixel's footprint
    # (`data.labels_to_network`); False: at its top-left camera pixel, as networks trained
    # before this field were, whose maps `LearnedMasks` then shifts back by half a pixel.
    centred: bool = True

    @classmethod
    def from_dict(cls, d: dict) -> SegNetConfig:
        """From a checkpoint's config; fields it predates take their defaults, except
        `centred`, which such checkpoints were not."""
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
        self.fine = None
        if cfg.fine_head:
            c = w[0] // 2
            self.fine = nn.ModuleDict(
                {
                    "input": _conv(4 if cfg.depth else 3, c),
                    "fuse": nn.Sequential(_conv(w[0] + c, c), SeparableBlock(c)),
                }
            )
        if cfg.fine_head and cfg.subpixel_head:
            raise ValueError("SegNetConfig: choose fine_head or subpixel_head, not both")
        self.head = nn.Conv2d(
            w[0] // 2 if cfg.fine_head else w[0],
            cfg.n_classes * (4 if cfg.subpixel_head else 1),
            1,
        )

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
        if self.fine is not None:
            y = F.interpolate(y, size=size, mode="bilinear", align_corners=False)
            y = self.fine["fuse"](torch.cat([y, self.fine["input"](x)], dim=1))
            return self.head(y)
        y = self.head(y)
        if self.cfg.subpixel_head:
            y = F.pixel_shuffle(y, 2)
            if y.shape[-2:] == size:
                return y
        return F.interpolate(y, size=size, mode="bilinear", align_corners=False)
