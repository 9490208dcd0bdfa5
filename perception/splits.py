"""The project's standard data set: train, validation and test splits from one command and seed.

    python -m perception.splits --out data/synth [--seed 100]

Each split is rendered from its own seed (the base seed plus a fixed offset), so the test
scenes never share a seed with the training scenes; the command resumes where it stopped
(`perception.data.splits`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.data.splits import DEFAULT_SEED, STANDARD, render_splits, split_configs
from perception.generate import report
from scenes import SCENE_NAMES
from scenes.arguments import seed


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.splits", description=__doc__.splitlines()[0]
    )
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--seed", type=seed, default=DEFAULT_SEED, help="base seed")
    p.add_argument("--scene", default="ycb_table", choices=SCENE_NAMES)
    p.add_argument("--models", type=Path, default=None, help="YCB-Video-layout object models")
    p.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    p.add_argument(
        "--only", nargs="*", choices=[s.name for s in STANDARD], help="render only these splits"
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from perception.data.generation import GenerationMismatch, worker_init
    from scenes import SceneError

    worker_init()

    cfgs = split_configs(
        args.out, args.seed, args.scene, args.models, args.workers, tuple(args.only or ())
    )
    try:
        summaries = render_splits(cfgs)
    except (SceneError, GenerationMismatch) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for cfg, summary in zip(cfgs, summaries, strict=True):
        print(report(cfg, summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
