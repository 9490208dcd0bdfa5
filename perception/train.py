"""Train W-PoseNet, the DenseFusion baseline, or the refiner on a frozen estimator.

    python -m perception.train --data DIR --out RUN [--model wposenet|densefusion]
        [--pair-encoding lrbp|els|con] [--no-dcm] [--lambda-dcm 1.0] [--width 0.5]
        [--crop 96] [--points 500] [--steps 12000] [--time-budget SECONDS]
    python -m perception.train --data DIR --out RUN_REF --stage refiner --estimator RUN/best.pt

Checkpoints (RUN/last.pt, RUN/best.pt) are written atomically; rerunning the same command
resumes from RUN/last.pt. Logs go to RUN/log.jsonl, curves to RUN/curves.png. CPU by
default, a GPU when present; several GPUs with `torchrun --nproc-per-node N -m perception.train`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.errors import PerceptionError
from perception.nn.architectures import TRAINABLE
from perception.training.loop_config import add_arguments, loop_config


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.train", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True, help="BOP dataset root")
    p.add_argument("--out", type=Path, required=True, help="run folder")
    p.add_argument("--split", default="train")
    p.add_argument("--val-split", default="val", help="for choosing checkpoints ('' for none)")
    p.add_argument("--stage", choices=("estimator", "refiner"), default="estimator")
    p.add_argument("--model", choices=TRAINABLE, default="wposenet")
    p.add_argument(
        "--init-colour",
        type=Path,
        help="a colour_coordinates checkpoint whose PSPNet starts the colour encoder"
        " (W-PoseNet's or DenseFusion's), trained on every object of this run",
    )
    p.add_argument("--estimator", type=Path, help="frozen estimator checkpoint (--stage refiner)")
    p.add_argument("--pair-encoding", choices=("lrbp", "els", "con"), default="lrbp")
    p.add_argument("--no-dcm", action="store_true", help="train without the DCM loss")
    p.add_argument("--lambda-dcm", type=float, default=1.0)
    p.add_argument(
        "--dcm-first", type=int, default=0, help="steps that train the DCM head alone first"
    )
    p.add_argument(
        "--rotation", choices=("quaternion", "6d"), default="quaternion", help="W-PoseNet's output"
    )
    p.add_argument(
        "--allocentric", action="store_true", help="rotation relative to the viewing ray"
    )
    p.add_argument("--width", type=float, default=0.5, help="ResNet-18 width multiplier")
    p.add_argument("--crop", type=int, default=96)
    p.add_argument("--points", type=int, default=500)
    p.add_argument("--model-points", type=int, default=500)
    p.add_argument("--refine-iterations", type=int, default=2)
    p.add_argument("--objects", type=int, nargs="*", help="BOP obj_ids (default: all)")
    p.add_argument("--val-samples", type=int, default=400)
    p.add_argument(
        "--appearance",
        type=_chance,
        default=0.0,
        metavar="P",
        help="the chance that a sample's colours are remixed (channels mixed, hue turned or "
        "grey), against reliance on the training textures' colours; default 0",
    )
    p.add_argument(
        "--colourless",
        type=_chance,
        default=0.0,
        metavar="P",
        help="the chance that a sample's crop is one flat colour, so that only its cloud tells "
        "its pose (for textures the network never saw); default 0",
    )
    add_arguments(p, steps=12000, batch=16, lr=1e-3, eval_every=500)
    p.add_argument("--cache", type=Path, default=None, help="where decoded crops are kept")
    return p


def _chance(text: str) -> float:
    value = float(text)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"{text} is not a chance: give a number from 0 to 1")
    return value


def config(args: argparse.Namespace):
    """The PoseTrainConfig that the options describe."""
    from perception.data.pose_dataset import Augmentation
    from perception.training.pose_training import PoseTrainConfig

    loop = loop_config(vars(args))
    return PoseTrainConfig(
        data=args.data,
        loop=loop,
        split=args.split,
        val_split=args.val_split,
        stage=args.stage,
        model=args.model,
        estimator=args.estimator,
        init_colour=args.init_colour,
        pair_encoding=args.pair_encoding,
        dcm=not args.no_dcm,
        lambda_dcm=args.lambda_dcm,
        dcm_first=args.dcm_first,
        rotation=args.rotation,
        allocentric=args.allocentric,
        width=args.width,
        crop=args.crop,
        points=args.points,
        model_points=args.model_points,
        refine_iterations=args.refine_iterations,
        objects=tuple(args.objects or ()),
        val_samples=args.val_samples,
        cache=args.cache,
        augmentation=Augmentation(appearance=args.appearance, colourless=args.colourless),
    )


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from perception.training.pose_training import train

    try:
        train(config(args))
    except (PerceptionError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
