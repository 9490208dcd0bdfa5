"""Clutter benchmark: the wall time of a clutter-removal episode (10 objects, pile and packed)
against a 5-object drop episode, same pose source, masks and hand, on the same seeds, in one
process (networks loaded once, as an evaluation's worker keeps them), and each one's time per
object placed.

python benchmarks/bench_clutter.py [--episodes 5] [--seed 9000]
    [--pose-source wposenet+verify] [--masks learned] [--hand franka] [--no-sleep]
    [--out benchmarks/results/clutter.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from report import cpu_name, write_json  # noqa: E402

from grasp_demo.episodes.episode import Episode, EpisodeConfig  # noqa: E402
from grasp_demo.episodes.resources import Resources  # noqa: E402

ROWS = (("drop", 5), ("pile", 10), ("packed", 10))


def run(args: argparse.Namespace) -> dict:
    resources = Resources()
    rows = {}
    # a first episode untimed: the networks' and grasp caches' loading is no episode's cost
    Episode(_config(args, "drop", 5, args.seed - 1), resources=resources).run()
    for placement, n in ROWS:
        seconds, placed, picked = [], 0, 0
        for k in range(args.episodes):
            start = time.perf_counter()
            result = Episode(_config(args, placement, n, args.seed + k), resources=resources).run()
            seconds.append(time.perf_counter() - start)
            placed += len(result.picks)
            picked += result.cleared
            print(f"{placement} seed {args.seed + k}: {seconds[-1]:.1f} s, {result.cleared} picked")
        rows[placement] = {
            "objects": n,
            "median_s": float(np.median(seconds)),
            "mean_s": float(np.mean(seconds)),
            "s_per_object": float(np.sum(seconds) / placed),
            "picked": picked,
            "placed": placed,
            "seconds": seconds,
        }
    drop = rows["drop"]["mean_s"]
    for r in rows.values():
        r["over_drop"] = r["mean_s"] / drop
    return rows


def _config(args, placement: str, n: int, seed: int) -> EpisodeConfig:
    return EpisodeConfig(
        seed=seed,
        placement=placement,
        n_objects=n,
        pose_source=args.pose_source,
        masks=args.masks,
        hand=args.hand,
        sleep=not args.no_sleep,
    )


def table(rows: dict) -> str:
    lines = [
        "| placement | objects | episode, mean s | median s | s per object | over drop | picked |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for name, r in rows.items():
        lines.append(
            f"| {name} | {r['objects']} | {r['mean_s']:.1f} | {r['median_s']:.1f} | "
            f"{r['s_per_object']:.2f} | {r['over_drop']:.2f} | {r['picked']}/{r['placed']} |"
        )
    return "\n".join(lines)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=9000)
    p.add_argument("--pose-source", default="wposenet+verify")
    p.add_argument("--masks", default="learned")
    p.add_argument("--hand", default="franka")
    p.add_argument("--no-sleep", action="store_true", help="every object simulated at rest too")
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/clutter.json"))
    args = p.parse_args()
    rows = run(args)
    print(table(rows))
    write_json(
        args.out,
        {
            "machine": {
                "cpu": cpu_name(),
                "cores": os.cpu_count(),
                "python": platform.python_version(),
            },
            "settings": vars(args) | {"out": str(args.out)},
            "rows": rows,
        },
    )


if __name__ == "__main__":
    main()
