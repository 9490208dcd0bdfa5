"""Scale-out benchmark: grasp evaluation and data generation throughput with 1 and 2 workers,
local processes against a local Ray cluster, each timed from the call to its last result
(pool or cluster start-up included), on the same seeds.

python benchmarks/bench_cluster.py [--episodes 8] [--frames 24] [--workers 1 2]
    [--out benchmarks/results/cluster.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from report import cpu_name, write_json  # noqa: E402

from grasp_demo.evaluation import EvaluationConfig, run_episodes  # noqa: E402
from perception.data.generation import GenerationConfig, generate  # noqa: E402
from scenes import cluster  # noqa: E402

BACKENDS = {"local processes": None, "Ray": cluster.LOCAL}


def _evaluation(workers: int, ray: str | None, args: argparse.Namespace) -> dict:
    # One worker runs the same number of episodes per worker as two do: the same seeds' start.
    n = args.episodes * workers // max(args.workers)
    cfg = EvaluationConfig(
        episodes=n, seed=args.seed, workers=workers, ray=ray, progress=False, **args.episode
    )
    start = time.perf_counter()
    episodes = run_episodes(cfg)
    wall = time.perf_counter() - start
    return {
        "items": n,
        "wall_s": wall,
        "per_hour": 3600 * n / wall,
        "outcomes": [[p["outcome"] for p in e["picks"]] for e in episodes],
    }


def _generation(workers: int, ray: str | None, args: argparse.Namespace, tmp: Path) -> dict:
    n = args.frames * workers // max(args.workers)
    out = tmp / f"gen_{workers}_{'ray' if ray else 'local'}"
    cfg = GenerationConfig(out, frames=n, seed=args.seed, workers=workers, ray=ray, progress=False)
    start = time.perf_counter()
    generate(cfg)
    wall = time.perf_counter() - start
    return {"items": n, "wall_s": wall, "per_hour": 3600 * n / wall}


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=8, help="with the most workers")
    p.add_argument("--frames", type=int, default=24, help="with the most workers")
    p.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    p.add_argument("--seed", type=int, default=300)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/cluster.json"))
    args = p.parse_args(argv)
    # The evaluation's defaults: oracle poses, the shipped segmentation's masks, 5 objects.
    args.episode = {"pose_sources": ("oracle",), "masks": "learned"}
    rows: dict = {"evaluation": {}, "generation": {}}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in args.workers:
            for name, ray in BACKENDS.items():
                key = f"{name}, {workers}"
                rows["evaluation"][key] = _evaluation(workers, ray, args)
                rows["generation"][key] = _generation(workers, ray, args, Path(tmp))
                print(key, {k: round(v[key]["wall_s"], 1) for k, v in rows.items()}, flush=True)
    result = {
        "benchmark": "cluster",
        "machine": {
            "cpu": cpu_name(),
            "cores": os.cpu_count(),
            "python": platform.python_version(),
        },
        "episode": {**args.episode, "seed": args.seed},
        "rows": rows,
    }
    one, most = min(args.workers), max(args.workers)
    print(f"machine: {result['machine']}")
    print(f"{'':44s} {'per hour':>9s} {'wall s':>7s} {'n':>3s} {'scaling':>8s} {'Ray/local':>9s}")
    for task, unit in (("evaluation", "episodes"), ("generation", "frames")):
        for workers in args.workers:
            for name in BACKENDS:
                r = rows[task][f"{name}, {workers}"]
                base = rows[task][f"{name}, {one}"]["per_hour"]
                r["scaling_efficiency"] = r["per_hour"] / (base * workers / one)
                local = rows[task][f"local processes, {workers}"]["per_hour"]
                r["of_local"] = r["per_hour"] / local
                label = f"{task} ({unit}), {name}, {workers}"
                print(
                    f"{label:44s} {r['per_hour']:9.0f} {r['wall_s']:7.1f} {r['items']:3d} "
                    f"{r['scaling_efficiency']:8.2f} {r['of_local']:9.2f}"
                )
    same = all(
        rows["evaluation"][f"Ray, {w}"]["outcomes"]
        == rows["evaluation"][f"local processes, {w}"]["outcomes"]
        for w in args.workers
    )
    result["same_outcomes"] = same
    print(f"the same outcomes through Ray as through local processes: {same}")
    if most > one:
        print(f"(scaling: throughput over {one} worker's times the workers)")
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
