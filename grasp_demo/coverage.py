"""Grasp coverage: for every object on seeded tables, whether a hand has a plan for it at its true
pose (candidates clear of the table and of the other objects, reachable by the arm from home),
without executing anything; per object and hand, and for either hand (a cell with both).

    python -m grasp_demo.coverage --scenes 50 --seed 3000 [--hands franka suction]
        [--placement drop|upright] [--models DIR] --out DIR

Writes coverage.md, coverage.json and coverage.png to DIR.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from grasp_demo.hands import HAND_NAMES
from scenes.arguments import seed
from scenes.outputs import refuse_overwrite
from scenes.robot.names import ROBOTS


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m grasp_demo.coverage", description=__doc__)
    p.add_argument("--scenes", type=int, default=50)
    p.add_argument("--seed", type=seed, default=3000)
    p.add_argument("--n-objects", type=int, default=5)
    p.add_argument("--hands", nargs="+", default=["franka", "suction"], choices=HAND_NAMES)
    p.add_argument("--placement", default="drop", choices=("drop", "upright"))
    p.add_argument("--models", type=Path, help="object models in the YCB-Video layout")
    p.add_argument("--robot", default="embedded", choices=ROBOTS)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--force", action="store_true")
    args = p.parse_args(argv)
    from grasp_demo.evaluation.coverage import (
        OUTPUTS,
        CoverageConfig,
        markdown,
        plot,
        run,
        summary,
    )

    if refuse_overwrite(args.out, OUTPUTS, args.force):
        return 2
    cfg = CoverageConfig(
        args.scenes,
        args.seed,
        args.n_objects,
        tuple(args.hands),
        args.placement,
        args.models,
        args.robot,
    )
    result = run(cfg)
    s = summary(result)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "coverage.json").write_text(
        json.dumps({"config": result.config, "summary": s}, indent=1)
    )
    (args.out / "coverage.md").write_text(markdown(result, s))
    plot(s, args.out / "coverage.png")
    print(markdown(result, s))
    print(f"wrote {', '.join(OUTPUTS)} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
