"""Render randomised scenes into a BOP-format dataset, on every core, resuming where it stopped.

    python -m perception.generate --scene ycb_table --frames N --out DIR --seed S [--split train] \
        [--placement drop|upright|pile|packed] [--n-objects N] [--workers W | --ray [ADDRESS]]

Frame k is its own scene, built from a seed derived from (S, k), so an interrupted run resumes
exactly (`perception.data.generation`). With `--ray` the frames are rendered by Ray tasks (a local
cluster, or the one at ADDRESS) and written here: the same files as the local path.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from scenes import SCENE_NAMES, cluster
from scenes.arguments import seed
from scenes.errors import SceneError
from scenes.placement_rules import PLACEMENTS, check_placement


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.generate", description=__doc__.splitlines()[0]
    )
    p.add_argument("--scene", default="ycb_table", choices=SCENE_NAMES)
    p.add_argument("--frames", type=int, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--split", default="train", help="train, val or test (any name)")
    cluster.add_arguments(p, "the rendering", "tasks")
    p.add_argument("--models", type=Path, default=None, help="YCB-Video-layout object models")
    p.add_argument(
        "--placement",
        default="drop",
        choices=PLACEMENTS,
        help="where the objects start: scattered (drop), standing apart (upright), heaped from a "
        "lifted box (pile), standing at touching distance (packed); default drop",
    )
    p.add_argument(
        "--n-objects",
        type=int,
        default=None,
        metavar="N",
        help="objects in every frame (default: drawn, 3-8 apart and 8-12 in clutter, or the "
        "placement's default with --no-randomize)",
    )
    p.add_argument(
        "--random-textures",
        type=float,
        default=0.0,
        metavar="P",
        help="the chance that an object wears a random appearance instead of its texture "
        "(frames for a segmentation that carries to new textures; default 0)",
    )
    p.add_argument(
        "--no-randomize",
        action="store_true",
        help="fixed lighting, table and camera (default: all randomised)",
    )
    return p


def report(cfg, summary: dict) -> str:
    """The line a finished run prints: where its frames are and how fast they came."""
    rate = summary["frames_per_second"]
    return (
        f"{cfg.out}/{cfg.split}: {summary['frames']} frames "
        f"({summary['rendered_now']} rendered now"
        + (f", {rate:.2f} frames/s" if rate else "")
        + ")"
    )


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    if args.frames < 1:
        p.error("--frames must be at least 1")
    if not 0.0 <= args.random_textures <= 1.0:
        p.error("--random-textures is a chance: give a number from 0 to 1")
    cluster.check_arguments(p, args.workers, args.ray)
    try:
        check_placement(args.placement, args.n_objects)
    except SceneError as exc:
        p.error(str(exc))
    from perception.data.generation import (
        GenerationConfig,
        GenerationMismatch,
        generate,
        worker_init,
    )

    worker_init()

    cfg = GenerationConfig(
        out=args.out,
        frames=args.frames,
        seed=args.seed,
        scene=args.scene,
        split=args.split,
        workers=args.workers,
        randomize=not args.no_randomize,
        models=args.models,
        textures=args.random_textures,
        ray=args.ray,
        placement=args.placement,
        n_objects=args.n_objects,
    )
    try:
        summary = generate(cfg)
    except (SceneError, GenerationMismatch, cluster.ClusterError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(report(cfg, summary))
    return 0


if __name__ == "__main__":
    sys.exit(main())
