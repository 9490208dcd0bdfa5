"""The colour encoder: a PSPNet on a ResNet-18-like backbone of configurable width (DenseFusion).

Dilated layers 3 and 4 keep the output stride at 8; the pyramid pools at 1, 2,
3 and 6 bins; three x2 upsampling stages return to full resolution with a
`d_rgb`-dimensional feature per pixel.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


class BasicBlock(nn.Module):
    def __init__(self, cin: int, cout: int, stride: int = 1, dilation: int = 1):
        super().__init__()
        self.conv1 = nn.Conv2d(cin, cout, 3, stride, dilation, dilation, bias=False)
        self.bn1 = nn.BatchNorm2d(cout)
        self.conv2 = nn.Conv2d(cout, cout, 3, 1, dilation, dilation, bias=False)
        self.bn2 = nn.BatchNorm2d(cout)
        self.shortcut = (
            nn.Sequential(nn.Conv2d(cin, cout, 1, stride, bias=False), nn.BatchNorm2d(cout))
            if stride != 1 or cin != cout
            else nn.Identity()
        )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.bn1(self.conv1(x)))
        return F.relu(self.bn2(self.conv2(y)) + self.shortcut(x))


def _layer(cin: int, cout: int, blocks: int, stride: int, dilation: int) -> nn.Sequential:
    layers = [BasicBlock(cin, cout, stride, dilation)]
    layers += [BasicBlock(cout, cout, 1, dilation) for _ in range(blocks - 1)]
    return nn.Sequential(*layers)


class ResNet18(nn.Module):
    """ResNet-18 with output stride 8; `width` scales every channel count (1.0 = 64..512)."""

    def __init__(self, width: float = 0.5):
        super().__init__()
        c = [max(8, int(round(ch * width))) for ch in (64, 128, 256, 512)]
        self.stem = nn.Sequential(
            nn.Conv2d(3, c[0], 7, 2, 3, bias=False),
            nn.BatchNorm2d(c[0]),
            nn.ReLU(inplace=True),
            nn.MaxPool2d(3, 2, 1),
        )
        self.layer1 = _layer(c[0], c[0], 2, 1, 1)
        self.layer2 = _layer(c[0], c[1], 2, 2, 1)
        self.layer3 = _layer(c[1], c[2], 2, 1, 2)
        self.layer4 = _layer(c[2], c[3], 2, 1, 4)
        self.out_channels = c[3]

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.layer4(self.layer3(self.layer2(self.layer1(self.stem(x)))))


class PyramidPooling(nn.Module):
    def __init__(self, cin: int, cout: int, bins=(1, 2, 3, 6)):
        super().__init__()
        self.bins = bins
        self.stages = nn.ModuleList(nn.Conv2d(cin, cin // 4, 1, bias=False) for _ in bins)
        self.bottleneck = nn.Conv2d(cin + len(bins) * (cin // 4), cout, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        h, w = x.shape[-2:]
        pyramid = [x] + [
            F.interpolate(
                stage(F.adaptive_avg_pool2d(x, b)),
                size=(h, w),
                mode="bilinear",
                align_corners=False,
            )
            for b, stage in zip(self.bins, self.stages, strict=True)
        ]
        return F.relu(self.bottleneck(torch.cat(pyramid, dim=1)))


class Upsample(nn.Module):
    def __init__(self, cin: int, cout: int):
        super().__init__()
        self.conv = nn.Conv2d(cin, cout, 3, padding=1)
        self.act = nn.PReLU()

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.act(
            self.conv(F.interpolate(x, scale_factor=2, mode="bilinear", align_corners=False))
        )


class PSPNet(nn.Module):
    """(B, 3, H, W) image -> (B, d_rgb, H, W) per-pixel colour features, or (B, N, d_rgb) at N
    chosen pixels (channels-last, as the point layers take them); H, W multiples of 8."""

    def __init__(self, width: float = 0.5, d_rgb: int = 32):
        super().__init__()
        self.backbone = ResNet18(width)
        c = self.backbone.out_channels
        mid = max(16, int(round(512 * width)))  # DenseFusion: 1024 at full width
        self.psp = PyramidPooling(c, mid)
        self.up1 = Upsample(mid, max(16, int(round(256 * width))))
        self.up2 = Upsample(self.up1.conv.out_channels, max(16, int(round(64 * width))))
        self.up3 = Upsample(self.up2.conv.out_channels, max(16, int(round(64 * width))))
        self.final = nn.Conv2d(self.up3.conv.out_channels, d_rgb, 1)
        self.d_rgb = d_rgb

    def forward(self, x: torch.Tensor, choose: torch.Tensor | None = None) -> torch.Tensor:
        """Features at every pixel, or at the flat pixel indices `choose` (B, N) only."""
        if x.shape[-1] % 8 or x.shape[-2] % 8:
            raise ValueError(f"crop size must be a multiple of 8, got {tuple(x.shape[-2:])}")
        # channels_last runs the convolutions about 1.5x faster on a CPU (oneDNN).
        x = x.contiguous(memory_format=torch.channels_last)
        y = self.up2(self.up1(self.psp(self.backbone(x))))
        if choose is None:
            return self.final(self.up3(y)).contiguous()
        return self._last_stage_at(y, choose)

    def _last_stage_at(self, y: torch.Tensor, choose: torch.Tensor) -> torch.Tensor:
        """The last upsampling stage and the output layer at the chosen pixels alone: the same
        numbers as at full resolution and then picked, for a tenth of the pixels' work, since
        an estimator samples a few hundred of a crop's thousands of pixels."""
        u = F.interpolate(y, scale_factor=2, mode="bilinear", align_corners=False)
        b, c, h, w = u.shape
        table = F.pad(u, (1, 1, 1, 1)).permute(0, 2, 3, 1).reshape(-1, c)  # padded pixels, C
        taps = torch.arange(3, device=choose.device)
        rows = (choose // w).unsqueeze(-1) + taps.repeat_interleave(3)  # (B, N, 9), padded
        cols = (choose % w).unsqueeze(-1) + taps.repeat(3)
        first = torch.arange(b, device=choose.device).view(b, 1, 1) * (h + 2) * (w + 2)
        idx = first + rows * (w + 2) + cols
        window = table.index_select(0, idx.reshape(-1)).view(b, -1, 9 * c)  # (B, N, 3x3xC)
        conv = self.up3.conv
        kernel = conv.weight.permute(0, 2, 3, 1).reshape(conv.out_channels, 9 * c)
        z = F.prelu(F.linear(window, kernel, conv.bias), self.up3.act.weight)
        return F.linear(z, self.final.weight.flatten(1), self.final.bias)  # (B, N, d_rgb)
