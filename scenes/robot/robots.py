"""The Panda's MuJoCo spec by name: the embedded model written from its kinematics, or the
Menagerie's, with the hand and the camera mounted."""

from __future__ import annotations

import mujoco

from scenes.errors import SceneError
from scenes.robot import names
from scenes.robot.hand_camera import mount_hand_camera
from scenes.robot.menagerie import build_menagerie_panda_spec
from scenes.robot.panda import build_panda_spec
from scenes.robot.suction_cup import mount_suction_cup

ROBOTS = {"embedded": build_panda_spec, "menagerie": build_menagerie_panda_spec}
assert tuple(ROBOTS) == names.ROBOTS


def build_robot_spec(
    robot: str = "embedded", hand: str = "franka", hand_camera: bool = True
) -> mujoco.MjSpec:
    """The Panda's spec by name: "embedded" (default) or "menagerie", with the Franka hand
    (default) or the vacuum cup ("suction") on its flange, and the RGB-D camera beside it."""
    if robot not in ROBOTS:
        raise SceneError(f"unknown robot {robot!r}; choose one of: {', '.join(ROBOTS)}")
    if hand not in names.HANDS:
        raise SceneError(f"unknown hand {hand!r}; choose one of: {', '.join(names.HANDS)}")
    spec = ROBOTS[robot]()
    spec = mount_suction_cup(spec) if hand == "suction" else spec
    return mount_hand_camera(spec) if hand_camera else spec
