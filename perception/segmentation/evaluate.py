"""Evaluate the segmentation network on a BOP split: per-class IoU, mean IoU, IoU of the objects
visible over more than half of their surface, and how often its masks still give a good pose.

    python -m perception.segmentation.evaluate --data DIR --split test [--checkpoint C] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.errors import PerceptionError
from perception.segmentation import guided_settings
from perception.shipped import SEGMENTATION_APPEARANCE
from scenes.outputs import command_line, refuse_overwrite


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.segmentation.evaluate", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="test")
    p.add_argument("--checkpoint", type=Path, help="default: the shipped weights")
    p.add_argument(
        "--pose-check",
        type=int,
        default=100,
        help="images on which to compare poses from learned and true masks",
    )
    p.add_argument(
        "--masks",
        choices=("learned", "instances"),
        default="learned",
        help="the network's classes, or its foreground named by the data set's models "
        "(docs/segmentation.md)",
    )
    p.add_argument(
        "--foreground",
        type=Path,
        default=SEGMENTATION_APPEARANCE,
        help="--masks instances: the network whose foreground the regions come from "
        "(default: the shipped appearance-trained one)",
    )
    p.add_argument("--out", type=Path, default=Path("eval_segmentation"))
    p.add_argument("--force", action="store_true")
    guided_settings.add_arguments(p)
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    import torch

    from perception.segmentation.evaluation import OUTPUTS, SegEvalConfig, evaluate, write_outputs

    if refuse_overwrite(args.out, OUTPUTS, args.force):
        return 2
    torch.set_flush_denormal(True)
    torch.set_num_threads(2)
    cfg = SegEvalConfig(
        data=args.data,
        split=args.split,
        checkpoint=args.checkpoint,
        pose_check=args.pose_check,
        masks=args.masks,
        foreground=args.foreground,
        guided=guided_settings.from_options(
            args.no_guided_filter, args.guided_radius, args.guided_eps
        ),
    )
    try:
        r = evaluate(cfg)
    except (PerceptionError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    r["command"] = command_line()
    print(write_outputs(r, args.out, f"Segmentation on {args.data}/{args.split}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
