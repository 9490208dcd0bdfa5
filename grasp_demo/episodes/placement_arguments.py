"""--placement and --n-objects, as the episode commands (grasp_demo.run, grasp_demo.evaluate)
take them."""

from __future__ import annotations

import argparse

from scenes.placements import DEFAULT_OBJECTS, PLACEMENTS


def add_placement_arguments(p: argparse.ArgumentParser) -> None:
    """--placement and --n-objects, as grasp_demo.run and grasp_demo.evaluate take them."""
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
