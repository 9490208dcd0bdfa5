"""Draw the paper's occlusion figure from evaluations already run, methods side by side.

    python -m perception.occlusion --runs DIR [DIR ...] [--methods NAME ...] --out DIR \\
        [--title TEXT]

Each DIR is a `perception.evaluate --out` folder (its instances.jsonl). Writes occlusion.md,
occlusion.json and occlusion.png (`perception.evaluation.occlusion_report`).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.occlusion", description=__doc__.splitlines()[0]
    )
    p.add_argument("--runs", type=Path, nargs="+", required=True, help="evaluation folders")
    p.add_argument("--methods", nargs="+", help="the methods to draw, in order (default: all)")
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--title", default="Accuracy against occlusion")
    p.add_argument("--force", action="store_true", help="overwrite an earlier figure")
    return p


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    from perception.evaluation import occlusion_report as report
    from scenes.outputs import refuse_overwrite

    if refuse_overwrite(args.out, report.OUTPUTS, args.force):
        return 2
    try:
        rows = report.choose(report.read_rows(args.runs), args.methods)
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(report.write(rows, args.out, args.title))
    print(f"wrote {', '.join(report.OUTPUTS)} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
