"""Grasp success over many seeded episodes, for several pose sources side by side.

    python -m grasp_demo.evaluate --scene ycb_table --episodes N --seed S \\
        --pose-source oracle [icp wposenet] [--masks learned|oracle] [--workers 2] [--out DIR]

Episode k uses scene seed S + k for every pose source, so all sources face the same
scenes. Success rates count attempts (objects for which a collision-free, reachable
grasp was found and executed); objects without a feasible grasp and objects that were
not perceived are counted separately. Writes grasp_results.md, .json and a PNG plot.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import re
import sys
import time
from collections import Counter, defaultdict
from pathlib import Path

import numpy as np

from scenes.outputs import refuse_overwrite

OUTPUTS = ("grasp_results.md", "grasp_results.json", "grasp_success.png")


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def _episode(job: tuple) -> dict:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    from grasp_demo.episode import Episode, EpisodeConfig

    scene, seed, source, n_objects, robot, checkpoint, refiner, masks = job
    cfg = EpisodeConfig(
        scene=scene,
        seed=seed,
        pose_source=source,
        n_objects=n_objects,
        robot=robot,
        checkpoint=checkpoint,
        refiner=refiner,
        masks=masks,
    )
    start = time.perf_counter()
    summary = Episode(cfg).run().summary()
    summary["wall_seconds"] = time.perf_counter() - start
    return summary


def aggregate(episodes: list[dict]) -> dict:
    by_source: dict[str, list[dict]] = defaultdict(list)
    for ep in episodes:
        by_source[ep["config"]["pose_source"]].append(ep)
    out = {}
    for source, eps in by_source.items():
        per_obj: dict[str, Counter] = defaultdict(Counter)
        errors: dict[str, list[float]] = defaultdict(list)
        reasons: Counter = Counter()
        for ep in eps:
            for p in ep["picks"]:
                per_obj[p["object"]][p["outcome"]] += 1
                if p["outcome"] in ("success", "failed") and p["pose_error"] is not None:
                    errors[p["object"]].append(p["pose_error"])
                if p["outcome"] != "success":
                    # Group by kind: drop the counts in brackets and the distances.
                    why = re.sub(r"\d+(\.\d+)? (mm|cm)", r"N \2", p["reason"].split(" (")[0])
                    reasons[f"{p['outcome']}: {why}"] += 1
        rows = {}
        total_s = total_n = 0
        for obj, c in sorted(per_obj.items()):
            n = c["success"] + c["failed"]
            total_s, total_n = total_s + c["success"], total_n + n
            lo, hi = wilson_interval(c["success"], n)
            rows[obj] = {
                "attempts": n,
                "successes": c["success"],
                "success_rate": c["success"] / n if n else None,
                "ci95": [lo, hi],
                "no_grasp": c["no grasp"],
                "not_perceived": c["not perceived"],
                "mean_pose_error_mm": 1000 * float(np.mean(errors[obj])) if errors[obj] else None,
            }
        lo, hi = wilson_interval(total_s, total_n)
        out[source] = {
            "episodes": len(eps),
            "per_object": rows,
            "overall": {
                "attempts": total_n,
                "successes": total_s,
                "success_rate": total_s / total_n if total_n else None,
                "ci95": [lo, hi],
                "no_grasp": sum(r["no_grasp"] for r in rows.values()),
                "not_perceived": sum(r["not_perceived"] for r in rows.values()),
            },
            "failure_reasons": dict(reasons.most_common()),
            "seconds_per_episode": float(np.mean([e["wall_seconds"] for e in eps])),
        }
    return out


def markdown(results: dict, title: str) -> str:
    sources = list(results)
    lines = [
        f"# {title}",
        "",
        "Success rate of attempted grasps, with 95% Wilson intervals; "
        "objects without a feasible grasp are counted apart.",
        "",
        "| object | " + " | ".join(sources) + " |",
        "|---|" + "---:|" * len(sources),
    ]
    objects = sorted({o for r in results.values() for o in r["per_object"]})
    for obj in objects:
        cells = []
        for s in sources:
            r = results[s]["per_object"].get(obj)
            if r is None or not r["attempts"]:
                cells.append(f"- (no grasp {r['no_grasp'] if r else 0})")
            else:
                cells.append(
                    f"{100 * r['success_rate']:.0f}% ({r['successes']}/{r['attempts']}"
                    f", no grasp {r['no_grasp']})"
                )
        lines.append(f"| {obj} | " + " | ".join(cells) + " |")
    cells = []
    for s in sources:
        o = results[s]["overall"]
        rate = f"{100 * o['success_rate']:.1f}%" if o["success_rate"] is not None else "-"
        cells.append(
            f"**{rate}** [{100 * o['ci95'][0]:.1f}, {100 * o['ci95'][1]:.1f}] "
            f"({o['successes']}/{o['attempts']})"
        )
    lines.append("| **all attempts** | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| pose source | episodes | no feasible grasp | not perceived | s per episode |",
        "|---|---:|---:|---:|---:|",
    ]
    for s in sources:
        r = results[s]
        lines.append(
            f"| {s} | {r['episodes']} | {r['overall']['no_grasp']} | "
            f"{r['overall']['not_perceived']} | {r['seconds_per_episode']:.1f} |"
        )
    for s in sources:
        lines += ["", f"Failure reasons ({s}):", ""]
        lines += [f"- {k}: {v}" for k, v in results[s]["failure_reasons"].items()] or ["- none"]
    return "\n".join(lines) + "\n"


def plot(results: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    objects = sorted({o for r in results.values() for o in r["per_object"]})
    fig, ax = plt.subplots(figsize=(12, 4.5))
    w = 0.8 / max(1, len(results))
    for k, (source, r) in enumerate(results.items()):
        rates, lo, hi = [], [], []
        for o in objects:
            row = r["per_object"].get(o)
            rate = row["success_rate"] if row and row["attempts"] else np.nan
            rates.append(100 * rate)
            # Clipped at 0: at a rate of 1 the interval's top equals it up to rounding.
            lo.append(max(0.0, 100 * (rate - row["ci95"][0])) if row and row["attempts"] else 0)
            hi.append(max(0.0, 100 * (row["ci95"][1] - rate)) if row and row["attempts"] else 0)
        ax.bar(np.arange(len(objects)) + k * w, rates, w, yerr=[lo, hi], capsize=2, label=source)
    ax.set_xticks(
        np.arange(len(objects)) + 0.4 - w / 2, objects, rotation=60, ha="right", fontsize=8
    )
    ax.set(ylabel="grasp success (%)", ylim=(0, 105), title="success of attempted grasps (95% CI)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m grasp_demo.evaluate", description=__doc__.splitlines()[0]
    )
    p.add_argument("--scene", default="ycb_table")
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--n-objects", type=int, default=5)
    p.add_argument("--pose-source", nargs="+", default=["oracle"])
    p.add_argument("--checkpoint", type=Path)
    p.add_argument("--refiner", type=Path)
    p.add_argument("--robot", default="embedded")
    p.add_argument(
        "--masks",
        default="learned",
        choices=("learned", "oracle"),
        help="the shipped segmentation network (default) or the renderer's (oracle)",
    )
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    p.add_argument("--out", type=Path, default=Path("grasp_eval"))
    p.add_argument("--force", action="store_true")
    p.add_argument(
        "--from-json", type=Path, help="rebuild the report from an earlier run's grasp_results.json"
    )
    args = p.parse_args(argv)
    if refuse_overwrite(args.out, OUTPUTS, args.force):
        return 2
    if args.from_json is not None:
        saved = json.loads(args.from_json.read_text())
        return _report(saved["episodes"], saved["command"], args)
    return _report(_run(args), " ".join(sys.argv), args)


def _run(args) -> list[dict]:
    from tqdm import tqdm

    jobs = [
        (
            args.scene,
            args.seed + k,
            s,
            args.n_objects,
            args.robot,
            args.checkpoint,
            args.refiner,
            args.masks,
        )
        for s in args.pose_source
        for k in range(args.episodes)
    ]
    episodes = []
    bar = tqdm(total=len(jobs), unit="episode", desc="episodes")
    if args.workers == 1:
        for job in jobs:
            episodes.append(_episode(job))
            bar.update(1)
    else:
        with mp.get_context("spawn").Pool(args.workers) as pool:
            for ep in pool.imap_unordered(_episode, jobs):
                episodes.append(ep)
                bar.update(1)
    bar.close()
    return episodes


def _report(episodes: list[dict], command: str, args) -> int:
    results = aggregate(episodes)
    first = episodes[0]["config"]
    seeds = sorted({e["config"]["seed"] for e in episodes})
    title = (
        f"Grasping on {first['scene']}, {len(seeds)} episodes from seed {seeds[0]}, "
        f"robot {first['robot']}, masks {first['masks']}"
    )
    args.out.mkdir(parents=True, exist_ok=True)
    md = markdown(results, title)
    (args.out / "grasp_results.md").write_text(md)
    (args.out / "grasp_results.json").write_text(
        json.dumps({"command": command, "results": results, "episodes": episodes}, indent=1)
    )
    plot(results, args.out / "grasp_success.png")
    print(md)
    print(f"wrote {', '.join(OUTPUTS)} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
