"""The long night: many seeded episodes on a local Ray cluster of two actors, one actor killed
part-way, every episode in the journal once, and each actor's memory followed through the run.

    python benchmarks/bench_soak.py [--episodes 1000] [--seed 20000]
        [--pose-source oracle wposenet+verify] [--kill-at 300] [--work runs/soak]
        [--out benchmarks/results/soak.json]

The episodes are `grasp_demo.evaluate`'s (`run_episodes`, its journal in WORK, so a stopped soak
resumes), split evenly over the pose sources, each seed under each source, the sources taken
in turn. Each episode's
summary carries the resident memory of the actor that ran it, read as the episode ended; the
growth of an actor is its memory at its last 10 episodes against its 50th (median of 11),
after the caches of the first episodes have filled. When the journal holds `--kill-at` episodes,
one actor is killed with SIGKILL in the middle of an episode: Ray restarts it and runs the
episode again, and the journal must still hold each episode exactly once. Writes OUT (JSON),
OUT's .png (memory per actor) and prints the table.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import sys
import threading
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from report import cpu_name, write_json  # noqa: E402

from grasp_demo.episodes.worker import ray_workers_in_an_episode  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
SETTLED = 50  # an actor's memory is measured against its 50th episode's
GROWTH_LIMIT = 0.10


def journal_lines(journal: Path) -> list[dict]:
    out = []
    for line in journal.read_text().splitlines() if journal.exists() else []:
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            pass  # a line being written
    return out


class Killer(threading.Thread):
    """Kills one actor in the middle of an episode once the journal holds `at` episodes."""

    def __init__(self, journal: Path, at: int):
        super().__init__(daemon=True)
        self.journal, self.at = journal, at
        self.killed: dict | None = None
        self.stop = threading.Event()

    def run(self) -> None:
        while not self.stop.is_set():
            done = len(journal_lines(self.journal))
            if done >= self.at:
                pids = ray_workers_in_an_episode()
                if pids:
                    time.sleep(1.0)  # inside the episode, past its scene's build
                    os.kill(pids[0], signal.SIGKILL)
                    self.killed = {"pid": pids[0], "after_episodes": done, "time": time.time()}
                    return
            self.stop.wait(0.5)


def growth(series: list[float]) -> float | None:
    """The last 10 episodes' memory against the 50th's (medians of up to 11), as a share."""
    if len(series) < SETTLED + 20:
        return None
    settled = statistics.median(series[SETTLED - 5 : SETTLED + 6])
    return statistics.median(series[-10:]) / settled - 1


def analyse(episodes: list[dict], wanted: int, killed: dict | None) -> dict:
    keys = [json.dumps(e["config"], sort_keys=True) for e in episodes]
    by_pid: dict[int, list[float]] = {}
    for e in episodes:
        w = e.get("worker") or {}
        if w.get("rss_mb") is not None:
            by_pid.setdefault(w["pid"], []).append(w["rss_mb"])
    actors = {
        str(pid): {
            "episodes": len(s),
            "rss_mb_first": s[0],
            "rss_mb_settled": statistics.median(s[SETTLED - 5 : SETTLED + 6])
            if len(s) > SETTLED
            else None,
            "rss_mb_last": s[-1],
            "rss_mb_max": max(s),
            "growth_after_settled": growth(s),
        }
        for pid, s in by_pid.items()
    }
    return {
        "episodes_wanted": wanted,
        "episodes_in_journal": len(episodes),
        "distinct_episodes": len(set(keys)),
        "lost": wanted - len(set(keys)),
        "doubled": len(keys) - len(set(keys)),
        "killed": killed,
        # the restarted actor's first episode is the one the kill interrupted, run again
        "retried_episode": _retried(episodes, killed),
        "actors": actors,
        "outcomes": {
            o: sum(p["outcome"] == o for e in episodes for p in e["picks"])
            for o in sorted({p["outcome"] for e in episodes for p in e["picks"]})
        },
        "seconds_per_episode": statistics.median(e["wall_seconds"] for e in episodes),
    }


def _retried(episodes: list[dict], killed: dict | None) -> dict | None:
    if killed is None:
        return None
    before = {(e.get("worker") or {}).get("pid") for e in episodes[: killed["after_episodes"]]}
    for e in episodes[killed["after_episodes"] :]:
        pid = (e.get("worker") or {}).get("pid")
        if pid not in before:
            c = e["config"]
            return {"pid": pid, "seed": c["seed"], "pose_source": c["pose_source"]}
    return None


def plot(episodes: list[dict], killed: dict | None, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    series: dict[int, tuple[list[int], list[float]]] = {}
    for i, e in enumerate(episodes, 1):
        w = e.get("worker") or {}
        if w.get("rss_mb") is not None:
            xs, ys = series.setdefault(w["pid"], ([], []))
            xs.append(i)
            ys.append(w["rss_mb"])
    for n, (pid, (xs, ys)) in enumerate(series.items(), 1):
        ax.plot(xs, ys, ".", ms=2, label=f"actor {n} (pid {pid}, {len(xs)} episodes)")
    if killed:
        ax.axvline(killed["after_episodes"], color="k", ls="--", lw=1)
        ax.text(killed["after_episodes"], ax.get_ylim()[0], " actor killed", va="bottom")
    ax.set_xlabel("episodes in the journal")
    ax.set_ylabel("actor resident memory after the episode (MB)")
    ax.set_title(f"Soak: {len(episodes)} episodes on a local Ray cluster of 2 actors")
    ax.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def table(result: dict) -> str:
    lines = [
        f"episodes: {result['episodes_in_journal']} in the journal, "
        f"{result['distinct_episodes']} distinct of {result['episodes_wanted']} "
        f"(lost {result['lost']}, doubled {result['doubled']})",
        f"killed: {result['killed']}; run again: {result['retried_episode']}",
        "",
        "| actor (pid) | episodes | MB first | MB at its 50th | MB last | MB max "
        "| growth after the 50th |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for pid, a in result["actors"].items():
        settled = f"{a['rss_mb_settled']:.0f}" if a["rss_mb_settled"] else "-"
        g = a["growth_after_settled"]
        lines.append(
            f"| {pid} | {a['episodes']} | {a['rss_mb_first']:.0f} | {settled} | "
            f"{a['rss_mb_last']:.0f} | {a['rss_mb_max']:.0f} | "
            + (f"{100 * g:+.1f}% |" if g is not None else "- |")
        )
    return "\n".join(lines)


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--episodes", type=int, default=1000)
    p.add_argument("--seed", type=int, default=20000)
    p.add_argument("--pose-source", nargs="+", default=["oracle", "wposenet+verify"])
    p.add_argument("--kill-at", type=int, default=300, help="episodes before an actor is killed")
    p.add_argument("--work", type=Path, default=ROOT / "runs/soak", help="the journal's folder")
    p.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/soak.json")
    args = p.parse_args()
    from grasp_demo.evaluation.grasp_success import JOURNAL, EvaluationConfig, run_episodes
    from scenes import cluster

    class Interleaved(EvaluationConfig):
        """The pose sources taken in turn, seed by seed (each seed under each source), so
        that every actor loads what each source needs within its first episodes."""

        def episode_configs(self):
            jobs, n = super().episode_configs(), self.episodes
            return [jobs[s * n + k] for k in range(n) for s in range(len(self.pose_sources))]

    per_source = args.episodes // len(args.pose_source)
    cfg = Interleaved(
        episodes=per_source,
        seed=args.seed,
        pose_sources=tuple(args.pose_source),
        masks="learned",
        workers=2,
        ray=cluster.LOCAL,
    )
    journal = args.work / JOURNAL
    killer = Killer(journal, args.kill_at)
    if len(journal_lines(journal)) < args.kill_at:  # a resumed soak past it kills none again
        killer.start()
    start = time.time()
    run_episodes(cfg, journal)
    killer.stop.set()
    episodes = journal_lines(journal)
    result = {
        "benchmark": "soak",
        "machine": {"cpu": cpu_name(), "cores": os.cpu_count()},
        "command": " ".join(sys.argv),
        "pose_sources": args.pose_source,
        "wall_s_this_run": time.time() - start,
        **analyse(episodes, per_source * len(args.pose_source), killer.killed),
    }
    growths = [a["growth_after_settled"] for a in result["actors"].values()]
    result["growth_limit"] = GROWTH_LIMIT
    result["growth_ok"] = all(g is None or g < GROWTH_LIMIT for g in growths)
    plot(episodes, killer.killed, args.out.with_suffix(".png"))
    print(table(result))
    write_json(args.out, result)
    return 0 if result["lost"] == 0 and result["doubled"] == 0 else 1


if __name__ == "__main__":
    sys.exit(main())
