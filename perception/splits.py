"""The project's standard data set: train, validation and test splits from one command and seed.

    python -m perception.splits --out data/synth [--seed 100]

Each split is rendered by `perception.generate` from its own seed (the base seed plus a
fixed offset), so the test scenes never share a seed with the training scenes, and the
validation split, not the test split, is what training uses to choose checkpoints. The
command resumes where it stopped and may be rerun at any time.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path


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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m perception.splits", description=__doc__.splitlines()[0]
    )
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="base seed")
    p.add_argument("--scene", default="ycb_table")
    p.add_argument("--models", type=Path, default=None, help="YCB-Video-layout object models")
    p.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    p.add_argument(
        "--only", nargs="*", choices=[s.name for s in STANDARD], help="render only these splits"
    )
    args = p.parse_args(argv)
    from perception import generate

    for spec in STANDARD:
        if args.only and spec.name not in args.only:
            continue
        code = generate.main(
            [
                "--scene",
                args.scene,
                "--frames",
                str(spec.frames),
                "--out",
                str(args.out),
                "--seed",
                str(split_seed(args.seed, spec)),
                "--split",
                spec.name,
                *(["--models", str(args.models)] if args.models else []),
                *(["--workers", str(args.workers)] if args.workers else []),
            ]
        )
        if code:
            return code
    return 0


if __name__ == "__main__":
    sys.exit(main())
