"""1x1 convolutions applied to per-point features held channels-last, (..., C), as matrix
products: on a CPU about 1.4 times a Conv1d's speed over (B, C, N), forward and backward.

The layers stay `nn.Conv1d` / `nn.Conv2d` modules, so checkpoints keep their names and shapes.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn


def pointwise(x: torch.Tensor, conv: nn.Conv1d | nn.Conv2d) -> torch.Tensor:
    """(..., C_in) -> (..., C_out): the 1x1 convolution `conv` at every point."""
    return F.linear(x, conv.weight.flatten(1), conv.bias)


def shared_mlp(x: torch.Tensor, layers: nn.Sequential) -> torch.Tensor:
    """A Sequential of 1x1 convolutions and ReLUs (and nested such Sequentials), in order."""
    for layer in layers:
        if isinstance(layer, nn.Conv1d | nn.Conv2d):
            x = pointwise(x, layer)
        elif isinstance(layer, nn.ReLU):
            x = torch.relu(x)
        elif isinstance(layer, nn.Sequential):
            x = shared_mlp(x, layer)
        else:
            raise TypeError(f"shared_mlp takes 1x1 convolutions and ReLUs, not {layer}")
    return x


def max_over_points(x: torch.Tensor) -> torch.Tensor:
    """(B, [S,] M, C) -> (B, [S,] C): the maximum over the M points of each group, per channel.

    As a max-pool over a channels-last (B, C, S, M) image, the memory order the features are
    already in: the same values and gradient as `x.max(dim=-2).values`, at about twice its
    speed forward and backward on a CPU, where a reduction with indices across a middle
    dimension is not vectorised. (B and S stay apart: pooling B * S rows of one pixel each
    has a backward three times slower.)
    """
    *lead, m, c = x.shape
    image = x.reshape(lead[0] if lead else 1, -1, m, c).permute(0, 3, 1, 2)
    return F.max_pool2d(image, kernel_size=(1, m)).permute(0, 2, 3, 1).reshape(*lead, c)
