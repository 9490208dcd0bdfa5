"""The hands a Panda can carry: the Franka parallel-jaw hand and a vacuum cup."""

from __future__ import annotations

from grasp_demo.hands.base import Hand, touching
from grasp_demo.hands.franka import FrankaHand
from grasp_demo.hands.suction import SuctionHand, SuctionHandConfig

HANDS: dict[str, type[Hand]] = {"franka": FrankaHand, "suction": SuctionHand}
# What an episode's --hand may be: one hand, or both with a tool change between them.
HAND_CHOICES = ("franka", "suction", "franka+suction", "suction+franka")


def make_hand(name: str) -> Hand:
    """The hand by name ("franka" or "suction"), with its default configuration."""
    if name not in HANDS:
        raise ValueError(f"unknown hand {name!r}; choose one of: {', '.join(HANDS)}")
    return HANDS[name]()


__all__ = [
    "HAND_CHOICES",
    "HANDS",
    "FrankaHand",
    "Hand",
    "SuctionHand",
    "SuctionHandConfig",
    "make_hand",
    "touching",
]
