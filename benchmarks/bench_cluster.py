"""Scale-out benchmark: grasp evaluation and data generation throughput with 1 and 2 workers,
local processes against a local Ray cluster, on the same seeds: from the call to the last
result (pool or cluster start-up included), and from the first result on (what a long run
gets; the start-up is reported apart).

python benchmarks/bench_cluster.py [--episodes 24] [--frames 60] [--workers 1 2]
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

from grasp_demo.episodes.worker import episodes_as_they_finish  # noqa: E402
from grasp_demo.evaluation.grasp_success import EvaluationConfig  # noqa: E402
from perception.data.generation import GenerationConfig, generate  # noqa: E402
from scenes import cluster  # noqa: E402

BACKENDS = {"local processes": None, "Ray": cluster.LOCAL}


def _rates(n: int, wall: float, first: float, last: float) -> dict:
    """Throughput with start-up (pool or cluster, workers' imports) and from the first result
    on (what a long run gets), and the start-up itself (seconds to the first result)."""
    return {
        "items": n,
        "wall_s": wall,
        "first_result_s": first,
        "per_hour": 3600 * n / wall,
        "steady_per_hour": 3600 * (n - 1) / (last - first),
    }


def _evaluation(workers: int, ray: str | None, args: argparse.Namespace) -> dict:
    n = args.episodes  # the same episodes for every row: scaling compares the same work
    cfg = EvaluationConfig(episodes=n, seed=args.seed, progress=False, **args.episode)
    start = time.perf_counter()
    arrivals, outcomes = [], {}
    for ep in episodes_as_they_finish(cfg.episode_configs(), workers, ray):
        arrivals.append(time.perf_counter() - start)
        outcomes[ep["config"]["seed"]] = [p["outcome"] for p in ep["picks"]]
    wall = time.perf_counter() - start
    return {
        **_rates(n, wall, arrivals[0], arrivals[-1]),
        "outcomes": [outcomes[k] for k in sorted(outcomes)],
    }


def _generation(workers: int, ray: str | None, args: argparse.Namespace, tmp: Path) -> dict:
    n = args.frames
    out = tmp / f"gen_{workers}_{'ray' if ray else 'local'}"
    cfg = GenerationConfig(out, frames=n, seed=args.seed, workers=workers, ray=ray, progress=False)
    start = time.perf_counter()
    summary = generate(cfg)
    wall = time.perf_counter() - start
    return _rates(n, wall, summary["first_frame_seconds"], summary["last_frame_seconds"])


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=24)
    p.add_argument("--frames", type=int, default=60)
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
    head = [
        "per hour",
        "wall s",
        "n",
        "scaling",
        "Ray/local",
        "steady/h",
        "scaling",
        "Ray/local",
    ]
    print(
        f"{'(steady: from the first result on)':44s} "
        + " ".join(f"{h:>9s}" for h in head)
        + f" {'start-up s':>10s}"
    )
    for task, unit in (("evaluation", "episodes"), ("generation", "frames")):
        for workers in args.workers:
            for name in BACKENDS:
                r = rows[task][f"{name}, {workers}"]
                for rate, tag in (("per_hour", ""), ("steady_per_hour", "steady_")):
                    base = rows[task][f"{name}, {one}"][rate]
                    r[f"{tag}scaling_efficiency"] = r[rate] / (base * workers / one)
                    r[f"{tag}of_local"] = r[rate] / rows[task][f"local processes, {workers}"][rate]
                cells = [f"{r['per_hour']:9.0f}", f"{r['wall_s']:9.1f}", f"{r['items']:9d}"]
                cells += [f"{r['scaling_efficiency']:9.2f}", f"{r['of_local']:9.2f}"]
                cells += [f"{r['steady_per_hour']:9.0f}", f"{r['steady_scaling_efficiency']:9.2f}"]
                cells += [f"{r['steady_of_local']:9.2f}", f"{r['first_result_s']:10.1f}"]
                print(f"{f'{task} ({unit}), {name}, {workers}':44s} " + " ".join(cells))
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
