"""The demo as a user waits for it: the wall time of `python -m grasp_demo.run --scene ycb_table`
(imports, networks, the episode, its recording) for several seeds, warm (the disk caches of
grasp sets, collision parts and verification filled) and, first, cold (an empty cache, as on a
fresh clone), with each run's outcome.

python benchmarks/bench_demo.py [--seeds 0 1 2 3 4] [--checkout DIR] [--out FILE.json]

`--checkout` times another checkout of the project (an older commit, for a before-and-after
table in one sitting) with this interpreter.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from report import cpu_name, write_json

ROOT = Path(__file__).resolve().parents[1]


def run_demo(checkout: Path, seed: int, cache: Path, recording: Path) -> dict:
    env = {**os.environ, "XDG_CACHE_HOME": str(cache), "PYTHONPATH": str(checkout)}
    env.setdefault("MUJOCO_GL", "egl")
    env["OPENBLAS_NUM_THREADS"] = "1"
    cmd = [sys.executable, "-m", "grasp_demo.run", "--scene", "ycb_table", "--seed", str(seed)]
    cmd += ["--save", str(recording)]
    start = time.perf_counter()
    done = subprocess.run(cmd, cwd=checkout, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed in {checkout}:\n{done.stderr[-2000:]}")
    picked = re.search(r"(\d+) of (\d+) picked in ([\d.]+) s", done.stdout)
    rows = [line.split()[:2] for line in done.stdout.splitlines() if re.match(r"^\d{3}_", line)]
    return {
        "seed": seed,
        "wall_s": wall,
        "episode_s": float(picked.group(3)),
        "picked": f"{picked.group(1)} of {picked.group(2)}",
        "outcomes": {name: outcome for name, outcome in rows},
    }


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    p.add_argument("--checkout", type=Path, default=ROOT, help="the project checkout to time")
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/demo.json"))
    args = p.parse_args(argv)
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=args.checkout, capture_output=True, text=True
    ).stdout.strip()
    with tempfile.TemporaryDirectory() as tmp:
        cache, rec = Path(tmp) / "cache", Path(tmp) / "rec"
        rec.mkdir()
        cold = run_demo(args.checkout, args.seeds[0], cache, rec / "cold.rrd")
        warm = [run_demo(args.checkout, s, cache, rec / f"warm{s}.rrd") for s in args.seeds]
    median = sorted(r["wall_s"] for r in warm)[len(warm) // 2]
    result = {
        "benchmark": "demo",
        "checkout": str(args.checkout),
        "commit": commit,
        "machine": {
            "cpu": cpu_name(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        },
        "cold": cold,
        "warm": warm,
        "warm_median_s": median,
        "warm_total_s": sum(r["wall_s"] for r in warm),
        # the same seed's run, cold and then warm
        "cold_over_warm": cold["wall_s"] / warm[0]["wall_s"],
    }
    print(f"machine: {result['machine']}; commit {commit}")
    print(f"{'run':12s} {'wall s':>7s} {'episode s':>10s}  picked")
    for label, r in [("cold", cold)] + [(f"warm {r['seed']}", r) for r in warm]:
        print(f"{label:12s} {r['wall_s']:7.1f} {r['episode_s']:10.1f}  {r['picked']}")
    print(
        f"warm median {median:.1f} s, total {result['warm_total_s']:.1f} s; cold / warm (seed "
        f"{args.seeds[0]}) {result['cold_over_warm']:.2f}"
    )
    write_json(args.out, result)
    print(json.dumps({r["seed"]: r["outcomes"] for r in warm}))
    return result


if __name__ == "__main__":
    main()
