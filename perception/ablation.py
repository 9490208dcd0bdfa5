"""Train the paper's ablation (Table III): three pair encodings, each without and with DCM,
on one equal budget, the same data, objects and seed.

    python -m perception.ablation --data data/synth --out runs/ablation [--steps 1500]
        [--objects 2 3 5 14 15 17] [--parallel 2]

Each variant is an ordinary `perception.train` run in OUT/<encoding>[_dcm]; rerunning the
command resumes every unfinished run from its last checkpoint. `python -m perception.results
--ablation OUT` evaluates them.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import sys
from pathlib import Path

ENCODINGS = ("els", "con", "lrbp")
# Six objects of different shapes, sizes and textures; the report names them.
DEFAULT_OBJECTS = (2, 3, 5, 14, 15, 17)


def variant_dir(out: Path, encoding: str, dcm: bool) -> Path:
    return out / f"{encoding}{'_dcm' if dcm else ''}"


def _train(argv: list[str]) -> int:
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from perception import train

    return train.main(argv)


def _decode(data: Path, objects: list[int]) -> None:
    from perception.dataset import CropConfig, PoseDataset

    for split in ("train", "val"):
        if (data / split).is_dir():
            PoseDataset(data, split, objects, CropConfig())


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m perception.ablation", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--steps", type=int, default=1500, help="optimisation steps per variant")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--objects", type=int, nargs="+", default=list(DEFAULT_OBJECTS))
    p.add_argument("--parallel", type=int, default=os.cpu_count() or 1, help="runs at once")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--bf16", action="store_true", help="bf16 autocast (CPUs with AMX, GPUs)")
    args = p.parse_args(argv)
    threads = max(1, (os.cpu_count() or 1) // max(1, args.parallel))
    commands = []
    for dcm in (False, True):
        for enc in ENCODINGS:
            commands.append(
                [
                    "--data",
                    str(args.data),
                    "--out",
                    str(variant_dir(args.out, enc, dcm)),
                    "--pair-encoding",
                    enc,
                    *([] if dcm else ["--no-dcm"]),
                    "--objects",
                    *map(str, args.objects),
                    "--steps",
                    str(args.steps),
                    "--batch",
                    str(args.batch),
                    "--seed",
                    str(args.seed),
                    "--threads",
                    str(threads),
                    "--eval-every",
                    str(max(1, args.steps // 3)),
                    *(["--bf16"] if args.bf16 else []),
                ]
            )
    _decode(args.data, args.objects)  # once, before the runs start side by side
    if args.parallel <= 1:
        codes = [_train(c) for c in commands]
    else:
        with mp.get_context("spawn").Pool(args.parallel, maxtasksperchild=1) as pool:
            codes = pool.map(_train, commands, chunksize=1)
    for c, code in zip(commands, codes, strict=True):
        print(f"{c[3]}: {'done' if code == 0 else f'failed ({code})'}")
    return max(codes)


if __name__ == "__main__":
    sys.exit(main())
