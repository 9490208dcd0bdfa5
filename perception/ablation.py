"""Train the paper's ablation (Table III): three pair encodings, each without and with DCM,
on one equal budget, the same data, objects and seed.

    python -m perception.ablation --data data/synth --out runs/ablation [--steps 1500]
        [--objects 2 3 5 14 15 17] [--parallel 2] [--init-colour RUN/best.pt]

Each variant is an ordinary `perception.train` run in OUT/<encoding>[_dcm]; rerunning the
command resumes every unfinished run from its last checkpoint. `python -m perception.results
--ablation OUT` evaluates them.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from perception.training.ablation import DEFAULT_OBJECTS, AblationConfig, run_ablation
from scenes.arguments import seed


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.ablation", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--steps", type=int, default=1500, help="optimisation steps per variant")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--objects", type=int, nargs="+", default=list(DEFAULT_OBJECTS))
    p.add_argument("--parallel", type=int, default=os.cpu_count() or 1, help="runs at once")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--bf16", action="store_true", help="bf16 autocast (CPUs with AMX, GPUs)")
    g = p.add_argument_group("the recipe every variant shares (default: the shipped one)")
    g.add_argument("--split", default="train", help="training split(s), e.g. train+views")
    g.add_argument("--rotation", choices=("quaternion", "6d"), default="quaternion")
    g.add_argument("--allocentric", action="store_true")
    g.add_argument("--crop", type=int, default=96)
    g.add_argument("--dcm-first", type=int, default=0)
    g.add_argument("--lambda-dcm", type=float, default=1.0)
    g.add_argument(
        "--init-colour",
        type=Path,
        default=None,
        help="a colour_coordinates checkpoint that starts every variant's colour encoder",
    )
    return p


def config(args: argparse.Namespace) -> AblationConfig:
    return AblationConfig(
        data=args.data,
        out=args.out,
        steps=args.steps,
        batch=args.batch,
        objects=tuple(args.objects),
        parallel=args.parallel,
        seed=args.seed,
        bf16=args.bf16,
        recipe={
            "split": args.split,
            "rotation": args.rotation,
            "allocentric": args.allocentric,
            "crop": args.crop,
            "dcm_first": args.dcm_first,
            "lambda_dcm": args.lambda_dcm,
            "init_colour": args.init_colour,
        },
    )


def main(argv: list[str] | None = None) -> int:
    cfg = config(parser().parse_args(argv))
    try:
        outcome = run_ablation(cfg)
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    for folder, error in outcome.items():
        print(f"{folder.name}: {'done' if error is None else f'failed ({error})'}")
    return 2 if any(outcome.values()) else 0


if __name__ == "__main__":
    sys.exit(main())
