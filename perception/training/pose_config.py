"""What one pose training run is (`PoseTrainConfig`): light, so that the commands and the
experiments that build runs load without torch (`perception.training.pose_training` trains them)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from perception.data.augmentation import Augmentation
from perception.errors import TrainingError
from perception.nn import architectures
from perception.training.loop_config import LoopConfig


@dataclass(frozen=True)
class PoseTrainConfig:
    """One pose training run: what is trained, on what, and how (`loop` holds the schedule)."""

    data: Path
    loop: LoopConfig
    split: str = "train"  # or several joined by "+": "train+views"
    val_split: str = "val"  # chooses best.pt ("" for none)
    stage: str = "estimator"  # or "refiner" (on the frozen `estimator`)
    model: str = "wposenet"  # or "densefusion", "colour_coordinates"
    # A colour_coordinates checkpoint whose PSPNet starts the colour encoder (W-PoseNet's or
    # the DenseFusion baseline's: the same PixelEncoder).
    init_colour: Path | None = None
    estimator: Path | None = None
    pair_encoding: str = "lrbp"  # or "els", "con"
    dcm: bool = True
    lambda_dcm: float = 1.0
    # Steps at the start that train the DCM head alone (no pose loss): the per-pixel model
    # coordinates, a dense and local signal, learn first.
    dcm_first: int = 0
    rotation: str = "quaternion"  # or "6d" (W-PoseNet)
    allocentric: bool = False  # W-PoseNet regresses the rotation relative to the viewing ray
    width: float = 0.5  # ResNet-18 width multiplier
    crop: int = 96
    points: int = 500
    model_points: int = 500
    refine_iterations: int = 2
    objects: tuple[int, ...] = ()  # BOP obj_ids (default: all)
    val_samples: int = 400
    cache: Path | None = None  # where decoded crops are kept (default DATA/cache)
    augmentation: Augmentation = field(default_factory=Augmentation)

    def __post_init__(self) -> None:
        if self.dcm_first and not (self.dcm and self.model == "wposenet"):
            raise TrainingError("dcm_first needs W-PoseNet with its DCM head")
        if self.crop % 8:
            raise TrainingError(f"the crop must be a multiple of 8, got {self.crop}")
        if self.stage not in ("estimator", "refiner"):
            raise TrainingError(f"stage must be 'estimator' or 'refiner', got {self.stage!r}")
        if self.model not in architectures.TRAINABLE:
            raise TrainingError(
                f"model must be one of {architectures.TRAINABLE}, got {self.model!r}"
            )
        if self.init_colour is not None and (
            self.stage != "estimator" or self.model not in ("wposenet", "densefusion")
        ):
            raise TrainingError(
                "--init-colour initialises the colour encoder of W-PoseNet or the DenseFusion"
                " baseline, not of the colour network itself or the refiner"
            )
        if self.stage == "refiner" and self.estimator is None:
            raise TrainingError(
                "the refiner stage needs a frozen estimator: --estimator CHECKPOINT"
            )

    @property
    def architecture(self) -> str:
        return "refiner" if self.stage == "refiner" else self.model
