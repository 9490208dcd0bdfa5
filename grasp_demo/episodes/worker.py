"""Where an evaluation's episodes run: in this process, in a pool of local processes, or on Ray
actors (`--ray`). Each worker keeps its networks and verification's per-object preparation
(`Resources`) from one episode to the next; an episode's result does not depend on where it ran.
"""

from __future__ import annotations

import gc
import multiprocessing as mp
import os
import time
from collections.abc import Iterator

from grasp_demo.episodes.episode import EpisodeConfig


class EpisodeWorker:
    """Runs episodes one after another, keeping what they load."""

    def __init__(self) -> None:
        os.environ.setdefault("MUJOCO_GL", "egl")
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        import torch

        torch.set_num_threads(1)  # one core a worker: threads would oversubscribe the machine
        from grasp_demo.episodes.resources import Resources

        self.resources = Resources()

    def run(self, cfg: EpisodeConfig) -> dict:
        """The episode's summary, with its wall time and the worker that ran it (its process
        and resident memory after the episode: what a long run's memory is followed by)."""
        from grasp_demo.episodes.episode import Episode

        start = time.perf_counter()
        summary = Episode(cfg, resources=self.resources).run().summary()
        summary["wall_seconds"] = time.perf_counter() - start
        # An episode leaves reference cycles that hold the scene's native buffers (MuJoCo's
        # model, data and renderers); Python's collector counts objects, not bytes, and reaches
        # them rarely, so a long-lived worker would grow by megabytes an episode without this.
        gc.collect()
        summary["worker"] = {"pid": os.getpid(), "rss_mb": resident_mb()}
        return summary


def ray_workers_in_an_episode() -> list[int]:
    """The processes of this machine's Ray actors running an episode now (to follow or kill)."""
    pids = []
    for entry in os.listdir("/proc"):
        try:
            with open(f"/proc/{entry}/cmdline", "rb") as f:
                cmdline = f.read()
        except (OSError, ValueError):
            continue
        if cmdline.startswith(b"ray::EpisodeWorker.run"):
            pids.append(int(entry))
    return pids


def resident_mb() -> float | None:
    """This process's resident memory (VmRSS), MB; None where /proc is not there."""
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return None


_worker: EpisodeWorker | None = None  # a pool process's own


def _pool_init() -> None:
    global _worker
    _worker = EpisodeWorker()


def _pool_episode(cfg: EpisodeConfig) -> dict:
    return _worker.run(cfg)


def episodes_as_they_finish(
    jobs: list[EpisodeConfig], workers: int | None = 1, ray: str | None = None
) -> Iterator[dict]:
    """Each job's summary as it finishes: on Ray actors when `ray` names a cluster
    (`scenes.cluster.LOCAL` starts one here), else in `workers` local processes (None: one a
    core; 1: this process)."""
    if not jobs:
        return
    if ray is not None:
        from scenes import cluster

        with cluster.connect(ray, cpus=workers if ray == cluster.LOCAL else None) as c:
            n = min(workers or c.cpus, c.cpus)
            if workers and workers > c.cpus:
                print(f"the cluster at {ray} has {c.cpus} CPUs: {n} workers, not {workers}")
            yield from cluster.map_actors(EpisodeWorker, jobs, n)
        return
    n = min(workers or os.cpu_count() or 1, len(jobs))
    if n == 1:
        worker = EpisodeWorker()
        for job in jobs:
            yield worker.run(job)
        return
    with mp.get_context("spawn").Pool(n, initializer=_pool_init) as pool:
        yield from pool.imap_unordered(_pool_episode, jobs)
