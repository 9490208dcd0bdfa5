"""Grasping benchmark: wall time of one pick and of one full episode, oracle poses, for each
hand (the Franka hand and the vacuum cup), without and with a rerun recording (its share of the
episode's time, and the file's size).

python benchmarks/bench_grasp.py [--episodes 5] [--hands franka suction]
    [--out benchmarks/results/grasp.json]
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


def _stats(values: list[float]) -> dict:
    return {"median": float(np.median(values)), "max": float(np.max(values)), "n": len(values)}


def bench_hand(hand: str, args: argparse.Namespace, tmp: Path) -> dict:
    """Episodes with one hand, each without and then with its recording."""
    picks, episodes, sim, recorded, sizes = [], [], [], [], []
    for k in range(args.episodes):
        # Each episode twice, without and with its recording, one after the other: the
        # machine's drift between them is small next to the recording's cost.
        cfg = EpisodeConfig(seed=args.seed + k, robot=args.robot, hand=hand)
        t = time.perf_counter()
        result = Episode(cfg).run()
        episodes.append(time.perf_counter() - t)
        for pick in result.picks:
            if pick.outcome in ("success", "failed"):  # attempts: perception, planning, motion
                picks.append(pick.seconds)
                sim.append(pick.sim_seconds)
        path = tmp / f"{hand}_episode{k}.rrd"
        t = time.perf_counter()
        Episode(replace(cfg, record=path)).run()
        recorded.append(time.perf_counter() - t)
        sizes.append(path.stat().st_size / 1e6)
    overhead = [r / e - 1 for r, e in zip(recorded, episodes, strict=True)]
    return {
        "pick_s": {**_stats(picks), "simulated_median": float(np.median(sim))},
        "episode_s": _stats(episodes),
        "recorded_episode_s": _stats(recorded),
        "recording_overhead": {
            "median": float(np.median(overhead)),
            "max": float(max(overhead)),
            "all_episodes": float(sum(recorded) / sum(episodes) - 1),
        },
        "recording_mb": {"median": float(np.median(sizes)), "max": float(max(sizes))},
    }


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=5)
    p.add_argument("--seed", type=int, default=100)
    p.add_argument("--robot", default="embedded")
    p.add_argument("--hands", nargs="+", default=["franka", "suction"])
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/grasp.json"))
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        hands = {hand: bench_hand(hand, args, Path(tmp)) for hand in args.hands}
    result = {
        "benchmark": "grasp",
        "robot": args.robot,
        "pose_source": "oracle",
        "machine": {
            "cpu": cpu_name(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        },
        "hands": hands,
    }
    print(f"machine: {result['machine']}")
    rows = (
        ("pick_s", "one pick (attempted)"),
        ("episode_s", "one episode (5 obj.)"),
        ("recorded_episode_s", "  the same, recorded"),
    )
    for hand, h in hands.items():
        print(f"{hand + ' hand':22s} {'median s':>9s} {'max s':>7s} {'n':>4s}")
        for key, label in rows:
            r = h[key]
            print(f"{label:22s} {r['median']:9.2f} {r['max']:7.2f} {r['n']:4d}")
        print(f"simulated time per pick: {h['pick_s']['simulated_median']:.1f} s")
        o, mb = h["recording_overhead"], h["recording_mb"]
        print(
            f"recording: {100 * o['median']:+.1f}% of the episode's time (max "
            f"{100 * o['max']:+.1f}%, {100 * o['all_episodes']:+.1f}% over all), "
            f"{mb['median']:.1f} MB per episode (max {mb['max']:.1f})"
        )
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
