"""Rendering randomised scenes into a BOP-format dataset, on every core or on a Ray cluster,
resuming where it stopped (the command is `python -m perception.generate`).

Frame k is its own scene, built from a seed derived from (S, k), so any frame
can be regenerated alone and a resumed run writes exactly what an
uninterrupted one would. Workers render and encode; this process writes, so the files are the
same wherever a frame was rendered. A frame counts as done once its record (written last,
atomically) exists; the scene JSON files are rebuilt from the records.
"""

from __future__ import annotations

import dataclasses
import json
import multiprocessing as mp
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

FRAMES_PER_SCENE = 100
CLUTTER_OBJECTS = (8, 12)  # a randomised pile's or packed group's object count, drawn
RECORDS = ".records"  # per-frame entries, hidden beside the images


@dataclass(frozen=True)
class GenerationConfig:
    """One split: how many frames of which scene, from which seed, where."""

    out: Path
    frames: int
    seed: int = 0
    scene: str = "ycb_table"
    split: str = "train"
    workers: int | None = None  # processes (default: every core)
    randomize: bool = True  # lighting, table, camera, object count and clutter
    models: Path | None = None  # YCB-Video-layout object models (default: the embedded ones)
    progress: bool = True
    textures: float = 0.0  # the chance that an object wears a random appearance
    ray: str | None = None  # render on Ray: a cluster's address, or scenes.cluster.LOCAL
    # where the objects start (scenes.placements): "pile" and "packed" are clutter, 8-12 objects
    # a frame where `n_objects` is None (randomised), else that many
    placement: str = "drop"
    n_objects: int | None = None

    def __post_init__(self) -> None:
        if self.frames < 1:
            raise ValueError(f"frames must be at least 1, got {self.frames}")
        if not 0.0 <= self.textures <= 1.0:
            raise ValueError(f"textures is a chance in [0, 1], got {self.textures}")


class GenerationMismatch(ValueError):
    """The output folder holds frames made with other settings: mixing them would corrupt it."""


def frame_seed(seed: int, index: int) -> int:
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def _render_one(job: tuple) -> tuple[int, dict[str, bytes], dict]:
    """Frame `index` of the split, encoded: (index, its files, its scene entries). Rendering and
    writing are apart so that a frame rendered on another machine is written here."""
    scene, seed, index, randomize, models, textures, placement, n_objects = job
    from perception.data import bop
    from scenes import Randomization, build_scene
    from scenes.placement_rules import CLUTTER

    rand = Randomization.full() if randomize else Randomization()
    rand = dataclasses.replace(rand, textures=textures)
    if n_objects is not None:
        rand = dataclasses.replace(rand, object_count=None)
    elif placement in CLUTTER and randomize:
        rand = dataclasses.replace(rand, object_count=CLUTTER_OBJECTS)
    # Without the hand camera, whose housing the fixed camera would see: a seed's frames stay
    # the ones it made before the camera was mounted.
    options = {"randomization": rand, "hand_camera": False}
    if placement != "drop" or n_objects is not None:  # a drop split's frames stay as they were
        options |= {"placement": placement, "n_objects": n_objects}
    with build_scene(scene, seed=frame_seed(seed, index), models=models, **options) as s:
        frame = s.render(amodal=True)
    files, entry = bop.encode_frame(index % FRAMES_PER_SCENE, frame)
    return index, files, entry


def _save(out: Path, split: str, rendered: tuple[int, dict[str, bytes], dict]) -> None:
    """A rendered frame's files, then its record (last: the frame counts as done once it
    exists)."""
    from perception.data import bop

    index, files, entry = rendered
    scene_id, im_id = divmod(index, FRAMES_PER_SCENE)
    folder = bop.scene_dir(out, split, scene_id)
    bop.write_encoded(folder, files)
    (folder / RECORDS).mkdir(exist_ok=True)
    bop.atomic_write_json(folder / RECORDS / f"{im_id:06d}.json", entry)


def _settings(cfg: GenerationConfig) -> dict:
    """What a split was generated with: a resumed run must match it exactly (random textures,
    a placement other than drop and a fixed object count are named only when used, so that
    splits made before them still resume)."""
    scene, seed, split, randomize, models = (
        cfg.scene,
        cfg.seed,
        cfg.split,
        cfg.randomize,
        cfg.models,
    )
    extra = {"textures": cfg.textures} if cfg.textures else {}
    if cfg.placement != "drop":
        extra["placement"] = cfg.placement
    if cfg.n_objects is not None:
        extra["n_objects"] = cfg.n_objects
    return extra | {
        "scene": scene,
        "seed": seed,
        "split": split,
        "randomize": randomize,
        "models": str(models) if models else None,
        "frames_per_scene": FRAMES_PER_SCENE,
    }


def _merge(out: Path, split: str, frames: int) -> None:
    from perception.data import bop

    for scene_id in range((frames + FRAMES_PER_SCENE - 1) // FRAMES_PER_SCENE):
        folder = bop.scene_dir(out, split, scene_id)
        records = sorted((folder / RECORDS).glob("*.json"))
        entries = {int(p.stem): json.loads(p.read_text()) for p in records}
        bop.write_scene_jsons(folder, entries)


def _done(out: Path, split: str, frames: int) -> set[int]:
    done = set()
    for index in range(frames):
        scene_id, im_id = divmod(index, FRAMES_PER_SCENE)
        if (out / split / f"{scene_id:06d}" / RECORDS / f"{im_id:06d}.json").exists():
            done.add(index)
    return done


def generate(cfg: GenerationConfig) -> dict:
    """Render the split's missing frames; returns a summary (frames, rendered now, rate)."""
    out = Path(cfg.out)
    start = time.perf_counter()
    # The cluster first: one that cannot be joined leaves nothing written.
    with _renderer(cfg) as render:
        _prepare(out, cfg)
        todo = sorted(set(range(cfg.frames)) - _done(out, cfg.split, cfg.frames))
        models = str(cfg.models) if cfg.models else None
        jobs = [
            (
                cfg.scene,
                cfg.seed,
                i,
                cfg.randomize,
                models,
                cfg.textures,
                cfg.placement,
                cfg.n_objects,
            )
            for i in todo
        ]
        written = _render_all(render(jobs), len(jobs), cfg, start) if jobs else []
    _merge(out, cfg.split, cfg.frames)
    elapsed = time.perf_counter() - start
    return {
        "frames": cfg.frames,
        "rendered_now": len(jobs),
        "seconds": elapsed,
        "frames_per_second": len(jobs) / elapsed if jobs and elapsed > 0 else None,
        # seconds from the start to the first and the last frame written: the start-up, and
        # the rate between them that a long run gets
        "first_frame_seconds": written[0] if written else None,
        "last_frame_seconds": written[-1] if written else None,
    }


def _prepare(out: Path, cfg: GenerationConfig) -> None:
    """Check a resumed split's settings, record them, and write the models once."""
    from perception.data import bop
    from scenes import ObjectSet

    settings = _settings(cfg)
    marker = out / f"generation_{cfg.split}.json"
    previous = json.loads(marker.read_text()) if marker.exists() else None
    if previous is not None and {k: previous.get(k) for k in settings} != settings:
        raise GenerationMismatch(
            f"{out} holds a {cfg.split} split generated with {previous}; resume it with the "
            "same arguments or write to another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    # A later run may extend the split with more frames; it never shrinks the record.
    frames_recorded = max(cfg.frames, previous["frames"] if previous else 0)
    bop.atomic_write_json(marker, {**settings, "frames": frames_recorded})
    if not (out / "models" / "models_info.json").exists():
        objects = ObjectSet.load(cfg.models)
        bop.write_models(out, [objects.get(n) for n in objects.names])


def _render_all(rendered, n: int, cfg: GenerationConfig, start: float) -> list[float]:
    """Write the `n` frames `rendered` yields; the seconds from `start` at which each was."""
    from tqdm import tqdm

    bar = tqdm(
        total=cfg.frames,
        initial=cfg.frames - n,
        unit="frame",
        disable=not cfg.progress,
        desc=f"{cfg.split} frames",
    )
    written = []
    for frame in rendered:
        _save(Path(cfg.out), cfg.split, frame)  # here, by this process: no shared filesystem
        written.append(time.perf_counter() - start)
        bar.update(1)
    bar.close()
    return written


@contextmanager
def _renderer(cfg: GenerationConfig) -> Iterator[Callable]:
    """A function from jobs to their frames as they are rendered: by Ray tasks on the cluster
    `cfg.ray` (joined here, left on exit), else by local processes."""
    if cfg.ray is None:
        yield lambda jobs: run_jobs(_render_one, jobs, cfg.workers)
        return
    from scenes import cluster

    with cluster.connect(cfg.ray, cpus=cfg.workers if cfg.ray == cluster.LOCAL else None) as c:
        workers = min(cfg.workers or c.cpus, c.cpus)
        yield lambda jobs: cluster.map_tasks(_render_one, jobs, workers)


def run_jobs(fn, jobs: list, workers: int | None):
    """fn(job) for each job, in this process (one worker) or a spawned pool (every core by
    default), yielding the results as they come."""
    workers = min(workers or os.cpu_count() or 1, max(1, len(jobs)))
    if workers == 1:
        yield from map(fn, jobs)
        return
    ctx = mp.get_context("spawn")  # each worker opens its own EGL context
    with ctx.Pool(workers, initializer=worker_init) as pool:
        yield from pool.imap_unordered(fn, jobs, chunksize=1)


def worker_init() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
