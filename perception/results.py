"""The project's results report: the paper's Tables I and III, the occlusion figure and the
depth-noise table on our rendered test split, regenerated from the weights by one command.

    python -m perception.results --data data/synth --out docs [--ablation runs/ablation]
        [--workers 2] [--force] [--no-verify]

Writes OUT/results.md and OUT/results/ (`perception.evaluation.results_report`).
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path

from perception.errors import PerceptionError
from perception.shipped import WEIGHTS
from scenes.outputs import refuse_overwrite


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.results", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="test")
    p.add_argument("--out", type=Path, default=Path("docs"))
    p.add_argument("--ablation", type=Path, help="folder of the ablation's six runs")
    p.add_argument("--work", type=Path, default=Path("eval/results_jobs"), help="job results")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--iterations", type=int, default=2, help="refinement iterations")
    p.add_argument("--weights", type=Path, default=WEIGHTS, help="folder of the weights")
    p.add_argument("--force", action="store_true", help="replace an earlier report")
    p.add_argument(
        "--no-verify",
        dest="verify",
        action="store_false",
        help="leave out the verified methods (the slowest evaluations)",
    )
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    if refuse_overwrite(args.out, ("results.md",), args.force):
        return 2
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from perception.evaluation.results_report import ReportConfig, report

    cfg = ReportConfig(
        data=args.data,
        out=args.out,
        split=args.split,
        work=args.work,
        ablation=args.ablation,
        workers=args.workers,
        iterations=args.iterations,
        weights=args.weights,
        verify=args.verify,
    )
    try:
        md = report(cfg)
    except (PerceptionError, ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
