"""Run one grasping episode: perceive, plan, pick, and record it.

python -m grasp_demo.run --scene ycb_table [--seed S] [--target NAME|all]
    [--pose-source wposenet+verify|icp+verify|wposenet+icp|wposenet|icp|oracle]
    [--masks learned|instances|oracle] [--no-second-look] [--robot embedded|menagerie]
    [--hand franka|suction|franka+suction]
    [--placement drop|upright|pile|packed] [--n-objects N] [--models DIR]
    [--save FILE.rrd] [--spawn | --connect [--url URL]] [--no-record] [--viewer] [--profile]

The masks default to the segmentation network's classes for the embedded objects and to regions
named by the models for a --models folder; the second look is on wherever the hand camera is
mounted and the poses are verified. Pile and packed scenes are cleared by the clutter-removal
protocol (grasp_demo.episodes.clutter_removal): the camera decides which object goes next,
until the table looks clear, two grasps in a row fail, or nothing seen has a plan; the table
lists the objects in the order they were taken.
The recording goes to recordings/<scene>_seed<S>.rrd unless --save names another file;
--spawn and --connect stream it to a rerun viewer as well (rerun's own script options).
--viewer opens MuJoCo's passive viewer (needs a display). --profile prints where the wall time
went, phase by phase (render, segmentation, pose network, verification, planning, IK, physics,
recording; `scenes.profiling`), and the real-time factor of the simulated motion.
"""

from __future__ import annotations

import argparse
import json
import sys
from contextlib import nullcontext
from pathlib import Path

from grasp_demo.episodes import options
from grasp_demo.episodes.options import DEFAULT_POSE_SOURCE, POSE_SOURCES
from grasp_demo.hands import HAND_CHOICES
from grasp_demo.recording import options as recording
from perception.segmentation.mask_choice import choose_masks
from scenes import SCENE_NAMES
from scenes.arguments import seed
from scenes.robot.names import ROBOTS


def parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m grasp_demo.run", description=__doc__.splitlines()[0]
    )
    p.add_argument("--scene", default="ycb_table", choices=SCENE_NAMES)
    p.add_argument("--seed", type=seed, default=0)
    options.add_placement_arguments(p)
    p.add_argument("--target", default="all", help="an object's name, or all (each in turn)")
    p.add_argument(
        "--pose-source",
        choices=POSE_SOURCES,
        default=DEFAULT_POSE_SOURCE,
        help="the shipped W-PoseNet and refiner, then verification against the image "
        "(default); icp+verify needs no network; oracle reads the simulator",
    )
    options.add_mask_arguments(p)
    p.add_argument(
        "--checkpoint", type=Path, help="W-PoseNet checkpoint (default: the shipped weights)"
    )
    p.add_argument(
        "--refiner",
        type=Path,
        help="refiner checkpoint (the shipped one goes with the shipped estimator)",
    )
    p.add_argument(
        "--segmentation",
        type=Path,
        help="segmentation checkpoint for --masks learned (default: shipped weights)",
    )
    p.add_argument("--robot", default="embedded", choices=ROBOTS, help="the Panda model")
    p.add_argument(
        "--hand",
        default="franka",
        choices=HAND_CHOICES,
        help="the Panda's end effector; franka+suction: a tool change to the cup for what the "
        "hand left on the table",
    )
    options.add_second_look_arguments(p)
    options.add_frame_prior_arguments(p)
    options.add_experience_argument(p)
    options.add_sleep_argument(p)
    p.add_argument("--models", type=Path, help="object models in the YCB-Video layout")
    recording.add_arguments(p)
    p.add_argument("--viewer", action="store_true", help="watch in MuJoCo's passive viewer")
    p.add_argument("--json", type=Path, help="also write the outcome as JSON")
    p.add_argument(
        "--profile",
        action="store_true",
        help="print the episode's wall time by phase (and keep it in --json)",
    )
    return p


def recording_options(args: argparse.Namespace, default_file: Path) -> recording.RecordingOptions:
    """The command's options as RecordingOptions. Without --save the recording still goes to
    `default_file` (this project runs mostly on machines without a display, where rerun's own
    default, spawning a viewer, would fail); --headless only rules out --spawn."""
    if args.serve or args.stdout:
        raise ValueError(
            "--serve and --stdout are not supported by this command; use --spawn, --connect "
            "[--url URL] or --save FILE.rrd"
        )
    if args.headless and args.spawn:
        raise ValueError("--headless and --spawn contradict each other; pass one")
    if args.no_record:
        if args.save or args.spawn or args.connect:
            raise ValueError("--no-record contradicts --save/--spawn/--connect; pass one")
        return recording.RecordingOptions()
    connect = (args.url or "") if args.connect or args.url else None
    return recording.RecordingOptions(Path(args.save or default_file), args.spawn, connect)


def default_recording(scene: str, seed: int, folder: Path = Path("recordings")) -> Path:
    """folder/<scene>_seed<S>.rrd, or the first free <scene>_seed<S>_<k>.rrd: running the demo
    again keeps the earlier recording and does not refuse (an explicit --save that exists
    does)."""
    path = folder / f"{scene}_seed{seed}.rrd"
    k = 2
    while path.exists():
        path = folder / f"{scene}_seed{seed}_{k}.rrd"
        k += 1
    return path


def main(argv: list[str] | None = None) -> int:
    p = parser()
    args = p.parse_args(argv)
    look = options.second_look(
        p,
        args.second_look,
        not args.no_hand_camera,
        args.look_margin,
        args.looks,
        (args.pose_source,),
    )
    masks, why = choose_masks(args.masks, args.models)

    try:
        record = recording_options(args, default_recording(args.scene, args.seed))
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if record.save is not None and record.save.exists():
        print(
            f"error: {record.save} exists; pass another --save (recordings are never overwritten)",
            file=sys.stderr,
        )
        return 2
    print(
        f"{args.scene} seed {args.seed}: pose source {args.pose_source}, masks {masks} ({why}), "
        f"second look {'on' if look else 'off'}, robot {args.robot}, hand {args.hand}",
        flush=True,
    )
    # What the episode runs with loads once the arguments are read (`--help` answers at once).
    from grasp_demo.episodes.episode import Episode, EpisodeConfig
    from grasp_demo.episodes.second_look import SecondLookConfig
    from perception.errors import CheckpointError
    from scenes import SceneError
    from scenes.profiling import profiling

    cfg = EpisodeConfig(
        scene=args.scene,
        seed=args.seed,
        n_objects=options.n_objects(args.placement, args.n_objects),
        placement=args.placement,
        target=args.target,
        pose_source=args.pose_source,
        masks=masks,
        robot=args.robot,
        hand=args.hand,
        hand_camera=not args.no_hand_camera,
        sleep=not args.no_sleep,
        frame_priors=not args.no_frame_priors,
        grasp_experience=args.grasp_experience,
        second_look=look,
        look=SecondLookConfig(margin=args.look_margin, looks=args.looks),
        models=args.models,
        checkpoint=args.checkpoint,
        refiner=args.refiner,
        segmentation=args.segmentation,
        record=record,
        viewer=args.viewer,
    )
    try:
        with profiling() if args.profile else nullcontext() as profile:
            result = Episode(cfg).run()
    except (SceneError, CheckpointError, ValueError, KeyError, RuntimeError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    print(outcome_table(result, tool_change="+" in args.hand, recording=record.save))
    summary = result.summary()
    if profile is not None:
        print(profile_report(profile, result))
        summary["profile"] = profile.as_dict()
    if args.json:
        args.json.write_text(json.dumps(summary, indent=1))
    return 0


def outcome_table(result, tool_change: bool, recording: Path | None) -> str:
    """Each pick's outcome (in clutter removal: in the order taken, then the objects never
    taken), and the count picked."""
    lines = [f"{'object':24s} {'outcome':12s} {'pose err':>9s} {'time':>6s}  detail"]
    order = sorted(result.picks, key=lambda p: (p.turn is None, p.turn or 0))
    for p in order if result.stopped else result.picks:
        err = f"{p.pose_error * 1000:6.1f} mm" if p.pose_error is not None else " " * 9
        by = f"{p.hand}: " if tool_change else ""  # which hand, after a tool change
        knocked = f"; knocked off {', '.join(p.knocked_off)}" if p.knocked_off else ""
        lines.append(
            f"{p.object:24s} {p.outcome:12s} {err} {p.seconds:5.1f}s  {by}{p.reason}{knocked}"
        )
    ok = sum(p.outcome == "success" for p in result.picks)
    lines.append(
        f"{ok} of {len(result.picks)} picked in {result.seconds:.1f} s"
        + (f"; stopped: {'; '.join(result.stopped)}" if result.stopped else "")
        + (f"; recording: {recording}" if recording else "")
    )
    return "\n".join(lines)


def profile_report(profile, result) -> str:
    """The phase table, then the simulated time against its wall time and physics alone."""
    simulated = sum(p.sim_seconds for p in result.picks)
    physics = profile.seconds.get("physics", 0.0)
    motion = sum(p.seconds for p in result.picks)
    lines = [f"wall time by phase (the innermost phase counts; {result.seconds:.1f} s episode)"]
    lines.append(profile.table())
    verification, network = profile.median_ms("verification"), profile.ms_per_item("pose network")
    if verification is not None and network is not None:
        lines.append(
            f"verification per object: median {verification:.1f} ms over "
            f"{profile.calls['verification']} calls, the search inside it included; the pose "
            f"network (W-PoseNet and its refiner) {network:.1f} ms per object over "
            f"{profile.items['pose network']} objects in {profile.calls['pose network']} frames"
        )
    if simulated:
        lines.append(
            f"simulated {simulated:.1f} s of motion: real-time factor {simulated / motion:.2f} "
            f"over the picks' {motion:.1f} s, {simulated / physics:.1f} for mj_step alone "
            f"({physics:.1f} s)"
            if physics
            else f"simulated {simulated:.1f} s"
        )
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
