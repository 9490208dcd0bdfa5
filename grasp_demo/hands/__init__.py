"""The hands a Panda can carry: the Franka parallel-jaw hand and a vacuum cup.

The hands' names are here; their classes (and MuJoCo with them) load on first use, so that a
command can offer the names as choices before anything heavy is imported.
"""

from __future__ import annotations

import importlib

from scenes.robot.names import HANDS as HAND_NAMES

# What an episode's --hand may be: one hand, or both with a tool change between them.
HAND_CHOICES = ("franka", "suction", "franka+suction", "suction+franka")
_EXPORTS = {
    "Hand": "grasp_demo.hands.base",
    "touching": "grasp_demo.hands.base",
    "FrankaHand": "grasp_demo.hands.franka",
    "SuctionHand": "grasp_demo.hands.suction",
    "SuctionHandConfig": "grasp_demo.hands.suction",
}


def __getattr__(name: str):
    if name == "HANDS":  # name -> the hand's class
        from grasp_demo.hands.franka import FrankaHand
        from grasp_demo.hands.suction import SuctionHand

        value = {"franka": FrankaHand, "suction": SuctionHand}
        assert tuple(value) == HAND_NAMES
    elif name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    else:
        raise AttributeError(f"module 'grasp_demo.hands' has no attribute {name!r}")
    globals()[name] = value
    return value


def make_hand(name: str):
    """The hand by name ("franka" or "suction"), with its default configuration (a Hand)."""
    if name not in HAND_NAMES:
        raise ValueError(f"unknown hand {name!r}; choose one of: {', '.join(HAND_NAMES)}")
    return __getattr__("HANDS")[name]()


__all__ = [
    "HAND_CHOICES",
    "HAND_NAMES",
    "HANDS",
    "FrankaHand",
    "Hand",
    "SuctionHand",
    "SuctionHandConfig",
    "make_hand",
    "touching",
]
