"""Grasp success over many seeded episodes, for several pose sources side by side.

    python -m grasp_demo.evaluate --scene ycb_table --episodes N --seed S \\
        --pose-source oracle [icp wposenet] [--masks learned|instances|oracle] [--models DIR] \\
        [--placement drop|upright|pile|packed] [--n-objects N] \\
        [--hand franka|suction|franka+suction] [--max-attempts 3] \\
        [--workers 2 | --ray [ADDRESS]] [--out DIR]

Episode k uses scene seed S + k for every pose source. Writes grasp_results.md, .json and a
PNG plot (`grasp_demo.evaluation.grasp_success`). Pile and packed scenes are cleared by the
clutter-removal protocol (`grasp_demo.episodes.clutter_removal`); the report adds what the picks
knocked off and why each hand stopped. Each episode is appended to OUT/episodes.jsonl as it ends:
the same command after a stop resumes where it stopped (`--force` starts over). With `--ray`
the episodes run on Ray actors: a local cluster, or the one at ADDRESS (docs/cluster.md).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from grasp_demo.episodes import options
from grasp_demo.episodes.options import POSE_SOURCES
from grasp_demo.hands import HAND_CHOICES
from perception.segmentation.mask_choice import choose_masks
from scenes import SCENE_NAMES, cluster
from scenes.arguments import seed
from scenes.outputs import command_line, refuse_overwrite
from scenes.robot.names import ROBOTS


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m grasp_demo.evaluate", description=__doc__.splitlines()[0]
    )
    p.add_argument("--scene", default="ycb_table", choices=SCENE_NAMES)
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--pose-source", nargs="+", default=["oracle"], choices=POSE_SOURCES)
    p.add_argument("--checkpoint", type=Path)
    p.add_argument("--refiner", type=Path)
    p.add_argument("--robot", default="embedded", choices=ROBOTS)
    p.add_argument("--hand", default="franka", choices=HAND_CHOICES)
    options.add_second_look_arguments(p)
    options.add_frame_prior_arguments(p)
    options.add_experience_argument(p)
    options.add_sleep_argument(p)
    options.add_mask_arguments(p)
    p.add_argument("--models", type=Path, help="object models in the YCB-Video layout")
    options.add_placement_arguments(p)
    p.add_argument(
        "--compare-second-look",
        action="store_true",
        help="run each verified pose source's episodes with the second look and without it, on "
        "the same seeds, side by side",
    )
    p.add_argument("--max-attempts", type=int, default=3, help="grasps tried per object")
    cluster.add_arguments(p, "the episodes", "actors")
    p.add_argument("--out", type=Path, default=Path("grasp_eval"))
    p.add_argument("--force", action="store_true")
    p.add_argument(
        "--from-json", type=Path, help="rebuild the report from an earlier run's grasp_results.json"
    )
    return p


def check(p: argparse.ArgumentParser, args: argparse.Namespace) -> bool:
    """Impossible input is refused before any worker starts (pose sources by their choices);
    whether the episodes take a second look."""
    for name in ("episodes", "n_objects", "max_attempts"):
        if getattr(args, name) is not None and getattr(args, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be at least 1, got {getattr(args, name)}")
    cluster.check_arguments(p, args.workers, args.ray)
    look = options.second_look(
        p,
        args.second_look,
        not args.no_hand_camera,
        args.look_margin,
        args.looks,
        tuple(args.pose_source),
    )
    if args.compare_second_look and not look:
        p.error(
            "--compare-second-look compares the second look with none: drop "
            "--no-second-look (and --no-hand-camera), and give a verified pose source"
        )
    return look


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    look = check(p, args)
    masks, why = choose_masks(args.masks, args.models)
    # What the episodes run with loads once the arguments are read (`--help` answers at once).
    from grasp_demo.evaluation.grasp_success import (
        JOURNAL,
        OUTPUTS,
        EvaluationConfig,
        run_episodes,
        write_report,
    )

    if refuse_overwrite(args.out, OUTPUTS, args.force):
        return 2
    if args.from_json is not None:
        saved = json.loads(args.from_json.read_text())
        episodes, command = saved["episodes"], saved["command"]
    else:
        print(
            f"{args.episodes} episodes from seed {args.seed}: masks {masks} ({why}), second "
            f"look {'on' if look else 'off'}, hand {args.hand}",
            flush=True,
        )
        cfg = EvaluationConfig(
            episodes=args.episodes,
            seed=args.seed,
            pose_sources=tuple(args.pose_source),
            scene=args.scene,
            n_objects=options.n_objects(args.placement, args.n_objects),
            placement=args.placement,
            robot=args.robot,
            hand=args.hand,
            hand_camera=not args.no_hand_camera,
            sleep=not args.no_sleep,
            frame_priors=not args.no_frame_priors,
            grasp_experience=args.grasp_experience,
            second_look=look,
            compare_look=args.compare_second_look,
            look_margin=args.look_margin,
            looks=args.looks,
            masks=masks,
            models=args.models,
            max_attempts=args.max_attempts,
            checkpoint=args.checkpoint,
            refiner=args.refiner,
            workers=args.workers,
            ray=args.ray,
        )
        journal = args.out / JOURNAL
        if args.force and journal.exists():
            journal.unlink()
        try:
            episodes = run_episodes(cfg, journal)
        except (ValueError, cluster.ClusterError) as e:  # another evaluation's journal; Ray
            print(f"error: {e}", file=sys.stderr)
            return 2
        command = command_line()
    print(write_report(episodes, command, args.out))
    print(f"wrote {', '.join(OUTPUTS)} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
