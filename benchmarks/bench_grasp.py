"""Grasping benchmark: wall time of one pick and of one full episode, oracle poses, without
and with a rerun recording (its share of the episode's time, and the file's size).

python benchmarks/bench_grasp.py [--episodes 5] [--out benchmarks/results/grasp.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from dataclasses import replace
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
    picks, episodes, sim, recorded, sizes = [], [], [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(args.episodes):
            # Each episode twice, without and with its recording, one after the other: the
            # machine's drift between them is small next to the recording's cost.
            cfg = EpisodeConfig(seed=args.seed + k, robot=args.robot)
            t = time.perf_counter()
            result = Episode(cfg).run()
            episodes.append(time.perf_counter() - t)
            for pick in result.picks:
                if pick.outcome in ("success", "failed"):  # attempts: perception, planning, motion
                    picks.append(pick.seconds)
                    sim.append(pick.sim_seconds)
            path = Path(tmp) / f"episode{k}.rrd"
            t = time.perf_counter()
            Episode(replace(cfg, record=path)).run()
            recorded.append(time.perf_counter() - t)
            sizes.append(path.stat().st_size / 1e6)
    overhead = [r / e - 1 for r, e in zip(recorded, episodes, strict=True)]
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
        "recorded_episode_s": {
            "median": float(np.median(recorded)),
            "max": float(np.max(recorded)),
            "n": len(recorded),
        },
        "recording_overhead": {
            "median": float(np.median(overhead)),
            "max": float(max(overhead)),
            "all_episodes": float(sum(recorded) / sum(episodes) - 1),
        },
        "recording_mb": {"median": float(np.median(sizes)), "max": float(max(sizes))},
    }
    print(f"machine: {result['machine']}")
    print(f"{'':22s} {'median s':>9s} {'max s':>7s} {'n':>4s}")
    rows = (
        ("pick_s", "one pick (attempted)"),
        ("episode_s", "one episode (5 obj.)"),
        ("recorded_episode_s", "  the same, recorded"),
    )
    for key, label in rows:
        r = result[key]
        print(f"{label:22s} {r['median']:9.2f} {r['max']:7.2f} {r['n']:4d}")
    print(f"simulated time per pick: {result['pick_s']['simulated_median']:.1f} s")
    o, mb = result["recording_overhead"], result["recording_mb"]
    print(
        f"recording: {100 * o['median']:+.1f}% of the episode's time (max {100 * o['max']:+.1f}%, "
        f"{100 * o['all_episodes']:+.1f}% over all), "
        f"{mb['median']:.1f} MB per episode (max {mb['max']:.1f})"
    )
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
