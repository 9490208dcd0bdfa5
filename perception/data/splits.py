"""The project's standard data set: train, validation and test splits from one seed (the command
is `python -m perception.splits`).

Each split is rendered by `perception.data.generation` from its own seed (the base seed plus a
fixed offset), so the test scenes never share a seed with the training scenes, and the
validation split, not the test split, is what training uses to choose checkpoints. The
command resumes where it stopped and may be rerun at any time.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the renderer loads when splits are made, not when the command starts
    from perception.data.generation import GenerationConfig


@dataclass(frozen=True)
class SplitSpec:
    name: str
    frames: int
    seed_offset: int


# 3000 training frames hold ~14,700 object instances (4.9 per frame); 1000 test frames
# show each of the 21 objects 180-290 times.
STANDARD: tuple[SplitSpec, ...] = (
    SplitSpec("train", 3000, 0),
    SplitSpec("val", 150, 100),
    SplitSpec("test", 1000, 200),
)
DEFAULT_SEED = 100


def split_seed(base: int, spec: SplitSpec) -> int:
    return base + spec.seed_offset


def split_configs(
    out: Path,
    seed: int = DEFAULT_SEED,
    scene: str = "ycb_table",
    models: Path | None = None,
    workers: int | None = None,
    only: tuple[str, ...] = (),
) -> list[GenerationConfig]:
    """The generation of each standard split (or of those in `only`), each from its own seed."""
    from perception.data.generation import GenerationConfig

    return [
        GenerationConfig(
            out=out,
            frames=spec.frames,
            seed=split_seed(seed, spec),
            scene=scene,
            split=spec.name,
            workers=workers,
            models=models,
        )
        for spec in STANDARD
        if not only or spec.name in only
    ]


def render_splits(cfgs: list[GenerationConfig]) -> list[dict]:
    """Render (or resume) each split; their summaries."""
    from perception.data.generation import generate

    return [generate(c) for c in cfgs]
