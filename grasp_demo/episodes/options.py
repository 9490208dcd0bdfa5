"""The options every episode command shares (grasp_demo.run, grasp_demo.evaluate): the
placement, the pose and mask sources, the second look, frame priors and the hand camera. Light,
so that the commands read and check them before perception, MuJoCo or rerun load."""

from __future__ import annotations

import argparse

from perception.segmentation.mask_choice import MASK_SOURCES
from scenes.placement_rules import DEFAULT_OBJECTS, PLACEMENTS

POSE_SOURCES = ("oracle", "icp", "wposenet", "wposenet+icp", "wposenet+verify", "icp+verify")
DEFAULT_POSE_SOURCE = "wposenet+verify"
# Views the hand camera takes at most while a pose stays ambiguous (SecondLookConfig.looks).
LOOKS = 2


def add_placement_arguments(p: argparse.ArgumentParser) -> None:
    """--placement and --n-objects."""
    p.add_argument(
        "--placement",
        default="drop",
        choices=PLACEMENTS,
        help="drop: scattered apart (default); upright: standing apart; pile: heaped from a "
        "lifted box; packed: standing at touching distance (both cleared as clutter)",
    )
    p.add_argument(
        "--n-objects",
        type=int,
        default=None,
        help="objects on the table (default: 5 apart, 10 in clutter; at most 12 in clutter)",
    )


def n_objects(placement: str, n: int | None) -> int:
    """--n-objects, or the placement's default."""
    return DEFAULT_OBJECTS[placement] if n is None else n


def add_mask_arguments(p: argparse.ArgumentParser) -> None:
    """--masks, whose default fits the object set (`perception.segmentation.mask_choice`)."""
    p.add_argument(
        "--masks",
        default=None,
        choices=MASK_SOURCES,
        help="the masks the poses are estimated in: learned (the shipped segmentation network's "
        "classes), instances (its foreground cut into regions named by the models) or oracle "
        "(the renderer's); default: learned for the embedded objects, which it was trained on, "
        "instances for a --models folder",
    )


def add_second_look_arguments(p: argparse.ArgumentParser) -> None:
    """--second-look / --no-second-look, --look-margin, --looks and --no-hand-camera."""
    p.add_argument(
        "--second-look",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="where a target's verified pose is ambiguous, look again with the hand camera from "
        "the view that tells the rival poses apart, and verify against both views (default: on "
        "where the hand camera is mounted and the pose source verifies)",
    )
    p.add_argument(
        "--look-margin",
        type=float,
        metavar="M",
        help="the score margin over the views (their mean score) above which a pose looked at "
        "again is confident (default: the one view's 0.3 over the square root of the number of "
        "views; the evaluation reports what others give)",
    )
    p.add_argument(
        "--looks",
        type=int,
        default=LOOKS,
        metavar="N",
        help=f"views the hand camera takes at most while a pose stays ambiguous (default {LOOKS})",
    )
    p.add_argument(
        "--no-hand-camera",
        action="store_true",
        help="the Panda without the RGB-D camera on its flange (as before it was mounted)",
    )


def second_look(
    p: argparse.ArgumentParser,
    asked: bool | None,
    hand_camera: bool,
    margin: float | None,
    looks: int,
    pose_sources: tuple[str, ...],
) -> bool:
    """Whether the episodes look twice: as `asked` (--second-look / --no-second-look), else
    wherever they can (the hand camera is mounted and some pose source verifies). Refuses, through
    the parser, a margin or a number of views without the look they are for, a look without the
    hand camera, a negative margin or no view at all."""
    if looks < 1:
        p.error(f"--looks must be at least 1, got {looks}")
    if margin is not None and margin < 0:
        p.error(f"--look-margin is a difference of scores, at least 0; got {margin}")
    if asked and not hand_camera:
        p.error(
            "--second-look looks with the hand camera: drop --no-hand-camera or pass "
            "--no-second-look"
        )
    look = (
        asked
        if asked is not None
        else hand_camera and any(s.endswith("+verify") for s in pose_sources)
    )
    if not look and (margin is not None or looks != LOOKS):
        p.error("--look-margin and --looks are the second look's: pass --second-look with them")
    return look


def add_sleep_argument(p: argparse.ArgumentParser) -> None:
    """--no-sleep."""
    p.add_argument(
        "--no-sleep",
        action="store_true",
        help="simulate every object at every step, at rest too: the physics of the rows "
        "measured before objects slept (December 2026)",
    )


def add_frame_prior_arguments(p: argparse.ArgumentParser) -> None:
    """--no-frame-priors."""
    p.add_argument(
        "--no-frame-priors",
        action="store_true",
        help="verify every object with the full search in every frame, instead of from its "
        "last verification where it has not moved",
    )


def add_experience_argument(p: argparse.ArgumentParser) -> None:
    """--grasp-experience."""
    p.add_argument(
        "--grasp-experience",
        default="default",
        type=_experience,
        metavar="FILE|default|none",
        help="rank the grasp candidates by their chance to hold in earlier trials as well as "
        "by their score: the shipped trials (default), a file from `python -m "
        "grasp_demo.experience`, or none",
    )


def _experience(value: str) -> str:
    from grasp_demo.planning.experience import load_experience

    try:
        load_experience(value)
    except (OSError, ValueError) as exc:
        raise argparse.ArgumentTypeError(str(exc)) from exc
    return value
