"""Grasping benchmark: wall time of one pick and of one full episode, oracle poses.

python benchmarks/bench_grasp.py [--episodes 5] [--out benchmarks/results/grasp.json]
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

from grasp_demo.episode import Episode, EpisodeConfig  # noqa: E402


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--robot", default="embedded")
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/grasp.json"))
    args = p.parse_args(argv)
    picks, episodes, sim = [], [], []
    for k in range(args.episodes):
        t = time.perf_counter()
        result = Episode(EpisodeConfig(seed=args.seed + k, robot=args.robot)).run()
        episodes.append(time.perf_counter() - t)
        for pick in result.picks:
            if pick.outcome in ("success", "failed"):  # attempts: perception, planning, motion
                picks.append(pick.seconds)
                sim.append(pick.sim_seconds)
    result = {
        "benchmark": "grasp",
        "robot": args.robot,
        "pose_source": "oracle",
        "machine": {
            "cpu": cpu_name(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        },
        "pick_s": {
            "median": float(np.median(picks)),
            "max": float(np.max(picks)),
            "n": len(picks),
            "simulated_median": float(np.median(sim)),
        },
        "episode_s": {
            "median": float(np.median(episodes)),
            "max": float(np.max(episodes)),
            "n": len(episodes),
        },
    }
    print(f"machine: {result['machine']}")
    print(f"{'':22s} {'median s':>9s} {'max s':>7s} {'n':>4s}")
    for key, label in (("pick_s", "one pick (attempted)"), ("episode_s", "one episode (5 obj.)")):
        r = result[key]
        print(f"{label:22s} {r['median']:9.2f} {r['max']:7.2f} {r['n']:4d}")
    print(f"simulated time per pick: {result['pick_s']['simulated_median']:.1f} s")
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
