"""The Franka Panda: an embedded model written from its kinematics, or the Menagerie's."""

from __future__ import annotations

import mujoco

from scenes.errors import SceneError
from scenes.robot.menagerie import build_menagerie_panda_spec
from scenes.robot.panda import build_panda_spec

ROBOTS = {"embedded": build_panda_spec, "menagerie": build_menagerie_panda_spec}


def build_robot_spec(robot: str = "embedded") -> mujoco.MjSpec:
    """The Panda's spec by name: "embedded" (default) or "menagerie"."""
    if robot not in ROBOTS:
        raise SceneError(f"unknown robot {robot!r}; choose one of: {', '.join(ROBOTS)}")
    return ROBOTS[robot]()


__all__ = ["ROBOTS", "build_robot_spec"]
