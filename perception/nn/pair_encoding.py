"""Pixel-pair feature encodings (W-PoseNet, Sec. III-B): each pixel paired with a random other.

lrbp: G(a, b) = P^T relu(U^T a o V^T b)   low-rank bilinear pooling (the paper's)
els:  G(a, b) = relu(W (a + b))           element-wise sum
con:  G(a, b) = relu(W [a; b])            concatenation
"""

from __future__ import annotations

import torch
from torch import nn

from perception.nn.pointwise import pointwise

ENCODINGS = ("lrbp", "els", "con")


def pair_partners(n: int, batch: int, generator: torch.Generator | None, device) -> torch.Tensor:
    """For each of n pixels, the index of a randomly chosen partner: (batch, n)."""
    return torch.randint(0, n, (batch, n), generator=generator, device="cpu").to(device)


class PairEncoding(nn.Module):
    def __init__(self, kind: str, d_in: int, d_out: int, rank: int = 64):
        super().__init__()
        if kind not in ENCODINGS:
            raise ValueError(
                f"unknown pair encoding {kind!r}; choose one of {', '.join(ENCODINGS)}"
            )
        self.kind = kind
        if kind == "lrbp":
            self.U = nn.Conv1d(d_in, rank, 1, bias=False)
            self.V = nn.Conv1d(d_in, rank, 1, bias=False)
            self.P = nn.Conv1d(rank, d_out, 1)
        else:
            self.W = nn.Conv1d(d_in * (2 if kind == "con" else 1), d_out, 1)

    def forward(self, a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
        """a, b: (B, N, C) features of each pixel and its partner -> (B, N, d_out)."""
        if self.kind == "lrbp":
            return pointwise(torch.relu(pointwise(a, self.U) * pointwise(b, self.V)), self.P)
        if self.kind == "els":
            return torch.relu(pointwise(a + b, self.W))
        return torch.relu(pointwise(torch.cat([a, b], dim=2), self.W))
