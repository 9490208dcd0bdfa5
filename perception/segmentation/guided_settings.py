"""The guided filter's settings and their command-line options, light, so that the tools that
read masks take their arguments before the filter (`guided_filter`) and torch load."""

from __future__ import annotations

import argparse
from dataclasses import dataclass


@dataclass(frozen=True)
class GuidedRefinement:
    """Settings of the guided filter, chosen on the validation split (README, segmentation)."""

    radius: int = 8  # window radius in camera pixels
    # Regularisation in squared colour units (colour in 0..1): larger follows the image's edges
    # less and smooths more. The rendered images' edges are crisp; a camera's noise and blur
    # would ask for a larger value.
    eps: float = 1e-4
    subsample: int = 4  # a and b computed at 1/subsample of the camera's resolution

    def __post_init__(self):
        if self.radius < self.subsample or self.subsample < 1 or self.eps <= 0:
            raise ValueError(
                f"GuidedRefinement needs radius >= subsample >= 1 and eps > 0, got {self}"
            )

    @property
    def key(self) -> str:
        """Identifies the masks it gives, for caches."""
        return f"gf{self.radius}-{self.eps:g}-{self.subsample}"


DEFAULT = GuidedRefinement()  # what LearnedMasks uses unless told otherwise (frozen: shareable)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """The refinement's command-line options, for the tools that read masks."""
    p.add_argument(
        "--no-guided-filter",
        action="store_true",
        help="the network's upsampled map, its outlines not refined",
    )
    p.add_argument("--guided-radius", type=int, default=DEFAULT.radius, help="camera pixels")
    p.add_argument("--guided-eps", type=float, default=DEFAULT.eps)


def from_options(off: bool, radius: int, eps: float) -> GuidedRefinement | None:
    """The refinement the options of `add_arguments` ask for (None: off)."""
    return None if off else GuidedRefinement(radius, eps)
