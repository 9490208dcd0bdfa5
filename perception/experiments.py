"""Short training experiments on one budget: what keeps W-PoseNet from learning orientation.

    python -m perception.experiments --data DIR --runs RUNS [--only NAME ...] [--steps 2000]
        [--objects 2 3 5 14 15 17] [--report docs/training_experiments]
    python -m perception.experiments --data DIR --runs RUNS --report-only

Each experiment trains RUNS/<name> (resumed if it exists; run one process per core with
disjoint --only lists), then the table, JSON and curves of every run found are written to
--report. `--list` names the experiments and what each changes.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from perception.training.ablation import DEFAULT_OBJECTS
from perception.training.experiments import BY_NAME, EXPERIMENTS, ExperimentConfig, report, run
from scenes.arguments import seed


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.experiments", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, help="BOP data root with train, views and val splits")
    p.add_argument("--runs", type=Path, help="where the runs live (outside the work tree)")
    p.add_argument("--only", nargs="+", choices=list(BY_NAME), help="these experiments")
    p.add_argument("--steps", type=int, default=2000, help="optimisation steps per experiment")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--objects", type=int, nargs="+", default=list(DEFAULT_OBJECTS))
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--bf16", action="store_true")
    p.add_argument("--threads", type=int, default=1, help="CPU threads per run")
    p.add_argument("--crop", type=int, default=96, help="every experiment's crop (unless its own)")
    p.add_argument("--report", type=Path, default=Path("docs/training_experiments"))
    p.add_argument("--report-only", action="store_true", help="train nothing; write the report")
    p.add_argument("--list", action="store_true", help="name the experiments and exit")
    return p


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    if args.list:
        for e in EXPERIMENTS:
            print(f"{e.name:16s} {e.question}  {e.options or ''}")
        return 0
    if args.data is None or args.runs is None:
        p.error("--data and --runs are needed (unless --list)")
    cfg = ExperimentConfig(
        data=args.data,
        runs=args.runs,
        steps=args.steps,
        batch=args.batch,
        objects=tuple(args.objects),
        seed=args.seed,
        bf16=args.bf16,
        threads=args.threads,
        crop=args.crop,
    )
    try:
        if not args.report_only:
            run(cfg, args.only or [e.name for e in EXPERIMENTS])
        rows = report(cfg, args.report)
    except (ValueError, FileNotFoundError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    kept = [name for name, r in rows.items() if r.get("earlier")]
    if kept:
        print(f"kept from the earlier report (no run in {cfg.runs}): {', '.join(kept)}")
    print(f"{len(rows)} experiments reported in {args.report}/experiments.md")
    return 0


if __name__ == "__main__":
    sys.exit(main())
