"""Train the shipped networks with the final recipe: the data, then each stage, resuming.

    python -m perception.recipe --data data/vsynth --runs RUNS [--only STAGE ...] [--print]
        [--weights DIR] [--precision auto|bf16|fp32] [-- --threads 1 ...]

Stages, in order: data, colour, wposenet, densefusion, wposenet_refiner, densefusion_refiner,
ablation. A long training stage runs in parts of 3,000 steps (colour 2, each network 14: a
first round of 4 on one schedule to step 12000, a second of 6 to 30000, then a third of 4 to
42000 on random appearances and clutter); at each part's end its weights are exported in half
precision to DIR/STAGE.pt (default perception/weights/recipe, in the checkout: commit them,
with DIR/parts.jsonl, the parts' cost), and the next part starts from them where RUNS no longer
holds the run, on another machine say. Every command resumes where it stopped, so rerunning
this command after a stop loses at most 100 steps with RUNS, at most the part under way
without. On two cores run the two networks side by side once `colour` is done: `--only wposenet
wposenet_refiner -- --threads 1` in one process, `--only densefusion densefusion_refiner --
--threads 1` in another. Options after `--` go to every `perception.train` command. `--print`
prints the commands as a shell script.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.errors import PerceptionError
from perception.training.recipe import BY_NAME, PROGRESS, commands, run


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.recipe", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True, help="BOP data root (made by `data`)")
    p.add_argument("--runs", type=Path, required=True, help="run folders (outside the checkout)")
    p.add_argument("--only", nargs="+", choices=list(BY_NAME), help="these stages, in order")
    p.add_argument("--print", action="store_true", help="print the commands; run nothing")
    p.add_argument(
        "--precision",
        choices=("auto", "bf16", "fp32"),
        default="auto",
        help="training precision: auto (the default) takes bf16 autocast where the hardware "
        "computes bf16 natively (AMX, AVX512-BF16, a GPU) and fp32 elsewhere",
    )
    p.add_argument(
        "--weights",
        type=Path,
        default=PROGRESS,
        help="where each training stage's weights are kept at the end of every part",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    extra: list[str] = []
    if "--" in argv:
        argv, extra = argv[: argv.index("--")], argv[argv.index("--") + 1 :]
    args = parser().parse_args(argv)
    try:
        todo = commands(args.data, args.runs, args.only, tuple(extra), args.weights, args.precision)
        if args.print:
            print("\n".join(c.shell() for c in todo))
            return 0
        for i, c in enumerate(todo, 1):
            print(f"[recipe {i}/{len(todo)}] {c.shell()}", flush=True)
            run(c)
    except (PerceptionError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
