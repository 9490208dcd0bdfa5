"""Where the shipped weights live (package data: `perception/weights/`)."""

from __future__ import annotations

from pathlib import Path

from perception.errors import CheckpointError

WEIGHTS = Path(__file__).resolve().parent / "weights"
SEGMENTATION = WEIGHTS / "segmentation.pt"
# Fine-tuned on frames whose objects wear random appearances: its foreground carries to textures
# no training used (docs/segmentation.md, "Appearances it never saw")
SEGMENTATION_APPEARANCE = WEIGHTS / "segmentation_appearance.pt"


def pose_weights() -> tuple[Path, Path | None]:
    """The shipped W-PoseNet and its refiner (None where none ships)."""
    estimator, refiner = WEIGHTS / "wposenet.pt", WEIGHTS / "refiner.pt"
    if not estimator.exists():
        raise CheckpointError(
            f"no shipped weights at {estimator} yet: train them with python -m perception.train"
            " and pass the checkpoint's path"
        )
    return estimator, refiner if refiner.exists() else None
