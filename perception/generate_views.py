"""Render cheap training views (objects re-posed in one compiled world) into instance crops,
on every core, resuming where it stopped.

    python -m perception.generate_views --out DIR --views N --seed S [--split views]

Chunk c of views is built from a seed derived from (S, c), so an interrupted run resumes
exactly (`perception.data.views`); `python -m perception.train --data DIR --split views` trains
on them.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from scenes.arguments import seed


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.generate_views", description=__doc__.splitlines()[0]
    )
    p.add_argument("--out", type=Path, required=True, help="BOP data root")
    p.add_argument("--views", type=int, required=True)
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--split", default="views")
    p.add_argument("--views-per-chunk", type=int, default=100)
    p.add_argument(
        "--placement",
        choices=("rest", "random"),
        default="rest",
        help="stable resting poses with a random yaw, or uniformly random orientations",
    )
    p.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    p.add_argument("--models", type=Path, default=None, help="YCB-Video-layout object models")
    return p


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    if args.views < 1 or args.views_per_chunk < 1:
        p.error("--views and --views-per-chunk must be at least 1")
    from perception.data.generation import worker_init
    from perception.data.views import ViewsConfig, ViewsMismatch, generate_views
    from scenes import SceneError

    worker_init()

    cfg = ViewsConfig(
        out=args.out,
        views=args.views,
        seed=args.seed,
        split=args.split,
        views_per_chunk=args.views_per_chunk,
        placement=args.placement,
        models=args.models,
        workers=args.workers,
    )
    try:
        s = generate_views(cfg)
    except (SceneError, ViewsMismatch) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rate = s["instances_per_second"]
    speed = f", {rate:.1f} instances/s" if rate else ""
    print(
        f"{cfg.out}/{cfg.split}: {s['chunks']} chunks, {s['instances']} instances "
        f"({s['rendered_now']} chunks rendered now{speed})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
