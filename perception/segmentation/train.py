"""Train the segmentation network on a rendered BOP dataset; resumable, with progress and curves.

    python -m perception.segmentation.train --data DIR --out RUN [--steps 4000] [--time-budget S]
        [--rgb-only] [--bf16] [--crop H W] [--hard-classes]

RUN/last.pt and RUN/best.pt (by validation mean IoU) are written atomically; the same
command resumes from RUN/last.pt. RUN/log.jsonl holds the log, RUN/curves.png the curves.
Under `torchrun --nproc-per-node N` it trains data-parallel (DDP), each process on `--batch`
images.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.errors import PerceptionError
from perception.training.loop_config import add_arguments, loop_config


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.segmentation.train", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument(
        "--split", default="train", help='a split, or several joined by "+": train+train_pile'
    )
    p.add_argument(
        "--val-split", default="val", help='validation: a split, or several joined by "+"'
    )
    add_arguments(p, steps=4000, batch=8, lr=2e-3, eval_every=250)
    p.add_argument(
        "--rgb-only", action="store_true", help="colour alone, without the depth channel"
    )
    p.add_argument(
        "--crop",
        type=int,
        nargs=2,
        metavar=("H", "W"),
        default=None,
        help="train on object-centred windows of this size (at the network's scale)",
    )
    p.add_argument(
        "--hard-classes",
        action="store_true",
        help="with --crop: centre windows more often on the objects with the lowest "
        "validation IoU (half the windows; updated at every validation)",
    )
    p.add_argument(
        "--init",
        type=Path,
        help="start from this segmentation checkpoint's weights (e.g. the shipped "
        "perception/weights/segmentation.pt), to fine-tune it on new frames",
    )
    return p


def config(args: argparse.Namespace):
    """The SegTrainConfig that the options describe."""
    from perception.segmentation.training import SegTrainConfig

    loop = loop_config(vars(args))
    return SegTrainConfig(
        data=args.data,
        loop=loop,
        split=args.split,
        val_split=args.val_split,
        rgb_only=args.rgb_only,
        crop=tuple(args.crop) if args.crop else None,
        hard_classes=args.hard_classes,
        init=args.init,
    )


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from perception.segmentation.training import train

    try:
        train(config(args))
    except (PerceptionError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
