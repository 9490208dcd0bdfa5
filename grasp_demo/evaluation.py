"""Grasp success over many seeded episodes, for several pose sources side by side (the command
is `python -m grasp_demo.evaluate`).

Episode k uses scene seed S + k for every pose source, so all sources face the same
scenes. Success rates count attempts (objects for which a collision-free, reachable
grasp was found and executed); objects without a feasible grasp and objects that were
not perceived are counted separately. Writes grasp_results.md, .json and a PNG plot.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import re
import time
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from grasp_demo.episode import EpisodeConfig

OUTPUTS = ("grasp_results.md", "grasp_results.json", "grasp_success.png")


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """95% Wilson score interval of a binomial proportion."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = successes / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


@dataclass(frozen=True)
class EvaluationConfig:
    """Which episodes: `episodes` seeds from `seed` on, each under every pose source."""

    episodes: int = 20
    seed: int = 0
    pose_sources: tuple[str, ...] = ("oracle",)
    scene: str = "ycb_table"
    n_objects: int = 5
    robot: str = "embedded"
    masks: str = "learned"
    checkpoint: Path | None = None
    refiner: Path | None = None
    workers: int = 1
    progress: bool = True

    def episode_configs(self) -> list[EpisodeConfig]:
        return [
            EpisodeConfig(
                scene=self.scene,
                seed=self.seed + k,
                pose_source=source,
                n_objects=self.n_objects,
                robot=self.robot,
                checkpoint=self.checkpoint,
                refiner=self.refiner,
                masks=self.masks,
            )
            for source in self.pose_sources
            for k in range(self.episodes)
        ]


def _episode(cfg: EpisodeConfig) -> dict:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    import torch

    torch.set_num_threads(1)
    from grasp_demo.episode import Episode

    start = time.perf_counter()
    summary = Episode(cfg).run().summary()
    summary["wall_seconds"] = time.perf_counter() - start
    return summary


def run_episodes(cfg: EvaluationConfig) -> list[dict]:
    """Every episode's summary, in parallel processes (one per worker)."""
    from tqdm import tqdm

    jobs = cfg.episode_configs()
    episodes = []
    bar = tqdm(total=len(jobs), unit="episode", desc="episodes", disable=not cfg.progress)
    if cfg.workers == 1:
        for job in jobs:
            episodes.append(_episode(job))
            bar.update(1)
    else:
        with mp.get_context("spawn").Pool(cfg.workers) as pool:
            for ep in pool.imap_unordered(_episode, jobs):
                episodes.append(ep)
                bar.update(1)
    bar.close()
    return episodes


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


def write_report(episodes: list[dict], command: str, out: Path) -> str:
    """grasp_results.md, .json and the plot in `out`; returns the markdown."""
    results = aggregate(episodes)
    first = episodes[0]["config"]
    seeds = sorted({e["config"]["seed"] for e in episodes})
    title = (
        f"Grasping on {first['scene']}, {len(seeds)} episodes from seed {seeds[0]}, "
        f"robot {first['robot']}, masks {first['masks']}"
    )
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(results, title)
    (out / "grasp_results.md").write_text(md)
    (out / "grasp_results.json").write_text(
        json.dumps({"command": command, "results": results, "episodes": episodes}, indent=1)
    )
    plot(results, out / "grasp_success.png")
    return md
