"""Render randomised scenes into a BOP-format dataset, on every core, resuming where it stopped.

    python -m perception.generate --scene ycb_table --frames N --out DIR --seed S [--split train]

Frame k is its own scene, built from a seed derived from (S, k), so any frame
can be regenerated alone and a resumed run writes exactly what an
uninterrupted one would. A frame counts as done once its record (written
last, atomically) exists; the scene JSON files are rebuilt from the records.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing as mp
import os
import sys
import time
from pathlib import Path

import numpy as np

FRAMES_PER_SCENE = 100
RECORDS = ".records"  # per-frame entries, hidden beside the images


class GenerationMismatch(ValueError):
    """The output folder holds frames made with other settings: mixing them would corrupt it."""


def frame_seed(seed: int, index: int) -> int:
    return int(np.random.SeedSequence([seed, index]).generate_state(1)[0])


def _render_one(job: tuple) -> int:
    out, split, scene, seed, index, randomize, models = job
    from perception import bop
    from scenes import Randomization, build_scene

    scene_id, im_id = divmod(index, FRAMES_PER_SCENE)
    folder = bop.scene_dir(Path(out), split, scene_id)
    rand = Randomization.full() if randomize else Randomization()
    with build_scene(scene, seed=frame_seed(seed, index), models=models, randomization=rand) as s:
        frame = s.render(amodal=True)
    entry = bop.write_frame(folder, im_id, frame)
    (folder / RECORDS).mkdir(exist_ok=True)
    bop.atomic_write_json(folder / RECORDS / f"{im_id:06d}.json", entry)
    return index


def _settings(scene: str, seed: int, split: str, randomize: bool, models: Path | None) -> dict:
    """What a split was generated with: a resumed run must match it exactly."""
    return {
        "scene": scene,
        "seed": seed,
        "split": split,
        "randomize": randomize,
        "models": str(models) if models else None,
        "frames_per_scene": FRAMES_PER_SCENE,
    }


def _merge(out: Path, split: str, frames: int) -> None:
    from perception import bop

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


def generate(
    out: Path,
    frames: int,
    seed: int,
    scene: str = "ycb_table",
    split: str = "train",
    workers: int | None = None,
    randomize: bool = True,
    models: Path | None = None,
    progress: bool = True,
) -> dict:
    """Library entry point of the command; returns a summary."""
    from perception import bop
    from scenes import ObjectSet

    out = Path(out)
    settings = _settings(scene, seed, split, randomize, models)
    marker = out / f"generation_{split}.json"
    previous = json.loads(marker.read_text()) if marker.exists() else None
    if previous is not None and {k: previous.get(k) for k in settings} != settings:
        raise GenerationMismatch(
            f"{out} holds a {split} split generated with {previous}; resume it with the same "
            "arguments or write to another --out"
        )
    out.mkdir(parents=True, exist_ok=True)
    # A later run may extend the split with more frames; it never shrinks the record.
    frames_recorded = max(frames, previous["frames"] if previous else 0)
    bop.atomic_write_json(marker, {**settings, "frames": frames_recorded})
    if not (out / "models" / "models_info.json").exists():
        objects = ObjectSet.load(models)
        bop.write_models(out, [objects.get(n) for n in objects.names])

    todo = sorted(set(range(frames)) - _done(out, split, frames))
    jobs = [
        (str(out), split, scene, seed, i, randomize, str(models) if models else None) for i in todo
    ]
    workers = workers or os.cpu_count() or 1
    start = time.perf_counter()
    if jobs:
        from tqdm import tqdm

        bar = tqdm(
            total=frames,
            initial=frames - len(jobs),
            unit="frame",
            disable=not progress,
            desc=f"{split} frames",
        )
        if workers == 1:
            for job in jobs:
                _render_one(job)
                bar.update(1)
        else:
            ctx = mp.get_context("spawn")  # each worker opens its own EGL context
            with ctx.Pool(workers, initializer=_worker_init) as pool:
                for _ in pool.imap_unordered(_render_one, jobs, chunksize=1):
                    bar.update(1)
        bar.close()
    _merge(out, split, frames)
    elapsed = time.perf_counter() - start
    return {
        "frames": frames,
        "rendered_now": len(jobs),
        "seconds": elapsed,
        "frames_per_second": len(jobs) / elapsed if jobs and elapsed > 0 else None,
    }


def _worker_init() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m perception.generate", description=__doc__.splitlines()[0]
    )
    p.add_argument("--scene", default="ycb_table")
    p.add_argument("--frames", type=int, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--split", default="train", help="train, val or test (any name)")
    p.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    p.add_argument("--models", type=Path, default=None, help="YCB-Video-layout object models")
    p.add_argument(
        "--no-randomize",
        action="store_true",
        help="fixed lighting, table and camera (default: all randomised)",
    )
    args = p.parse_args(argv)
    if args.frames < 1:
        p.error("--frames must be at least 1")
    _worker_init()
    from scenes import SceneError

    try:
        summary = generate(
            args.out,
            args.frames,
            args.seed,
            args.scene,
            args.split,
            args.workers,
            not args.no_randomize,
            args.models,
        )
    except (SceneError, GenerationMismatch) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    rate = summary["frames_per_second"]
    print(
        f"{args.out}/{args.split}: {summary['frames']} frames "
        f"({summary['rendered_now']} rendered now"
        + (f", {rate:.2f} frames/s" if rate else "")
        + ")"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
