"""Validation ADD(S) AUC against samples seen, on a log scale, and the samples the trend of one
run would need to reach the paper's accuracy.

    python -m perception.scaling RUN [RUN ...] --out docs/scaling.png [--target 87.1]
        [--ends STEP STEP ...] [--revalidate NAME CKPT [CKPT ...] --data D --split val]

The trend is fitted to the first RUN: the later half of its validations, or with `--ends` the
validations at the steps where its cosine schedules ended (a run in rounds, each a warm
restart, compares like with like only there); the JSON beside the PNG holds the curves, the
trend and the estimate (`perception.training.scaling`). `--revalidate` adds a curve of
checkpoints validated again on `--split` of `--data` as training validates: a run whose later
round validated on other frames, put back on the set of the earlier rounds.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from perception.training.scaling import (
    PAPER_ADDS_AUC,
    batch_of,
    curve,
    fit,
    fit_at,
    plot,
    revalidated_curve,
)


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
    p.add_argument(
        "--revalidate",
        nargs="+",
        action="append",
        metavar=("NAME", "CKPT"),
        help="a curve NAME of these checkpoints (one run's steps) validated again on --split",
    )
    p.add_argument("--data", type=Path, help="the data set of --revalidate")
    p.add_argument("--split", default="val", help="the split of --revalidate")
    return p


def _label(run: Path) -> str:
    return run.stem if run.is_file() else run.name


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    for series in args.revalidate or []:
        if len(series) < 2:
            p.error(f"--revalidate {series[0]}: name a curve, then its checkpoints")
        if args.data is None:
            p.error("--revalidate needs --data, the data set holding --split")
    try:
        curves = {_label(r): curve(r) for r in args.runs}
        for name, *ckpts in args.revalidate or []:
            curves[name] = revalidated_curve([Path(c) for c in ckpts], args.data, args.split)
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
