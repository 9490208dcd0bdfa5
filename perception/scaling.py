"""Validation ADD(S) AUC against samples seen, on a log scale, and the samples the trend of one
run would need to reach the paper's accuracy.

    python -m perception.scaling RUN [RUN ...] --out docs/scaling.png [--target 87.1]
        [--ends STEP STEP ...]

The trend is fitted to the first RUN: the later half of its validations, or with `--ends` the
validations at the steps where its cosine schedules ended (a run in rounds, each a warm
restart, compares like with like only there); the JSON beside the PNG holds the curves, the
trend and the estimate (`perception.training.scaling`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from perception.training.scaling import PAPER_ADDS_AUC, batch_of, curve, fit, fit_at, plot


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.scaling", description=__doc__.split("\n")[0]
    )
    p.add_argument(
        "runs", type=Path, nargs="+", help="run folders or checkpoints (the first is fitted)"
    )
    p.add_argument("--out", type=Path, required=True, help="the PNG (a .json is written beside)")
    p.add_argument("--target", type=float, default=PAPER_ADDS_AUC)
    p.add_argument(
        "--ends",
        type=int,
        nargs="+",
        help="fit the validations at these steps only: where each round's schedule ended",
    )
    return p


def _label(run: Path) -> str:
    return run.stem if run.is_file() else run.name


def main(argv: list[str] | None = None) -> int:
    args = parser().parse_args(argv)
    try:
        curves = {_label(r): curve(r) for r in args.runs}
        samples, auc = curves[_label(args.runs[0])]
        trend = (
            fit(samples, auc)
            if args.ends is None
            else fit_at(samples, auc, args.ends, batch_of(args.runs[0]))
        )
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    args.out.parent.mkdir(parents=True, exist_ok=True)
    plot(curves, trend, args.target, args.out)
    need = trend.samples_for(args.target)
    summary = {
        "runs": {
            k: {"samples": s.tolist(), "add_s_auc": a.tolist()} for k, (s, a) in curves.items()
        },
        "trend": {
            "slope_per_decade": trend.slope,
            "intercept": trend.intercept,
            "fitted_from_samples": trend.fitted_from,
            "fitted_at_steps": args.ends,
            "run": args.runs[0].name,
        },
        "target": args.target,
        "samples_for_target": need,
    }
    args.out.with_suffix(".json").write_text(json.dumps(summary, indent=1))
    print(
        f"{_label(args.runs[0])}: {trend.slope:.1f} ADD(S) AUC points per tenfold samples; "
        f"{args.target} at about {need:.2g} samples on that trend"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
