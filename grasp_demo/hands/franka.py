"""The Franka hand: a parallel-jaw gripper whose antipodal grasps come from `grasp_demo.grasps`."""

from __future__ import annotations

import mujoco
import numpy as np

from grasp_demo.controller import ArmController, ControlFailure
from grasp_demo.grasps import GraspConfig, GraspSet, cached_grasps, hand_collides
from grasp_demo.hands.base import Hand, touching
from scenes.objects.model import ObjectModel
from scenes.robot import names

# The open hand's fingertips and palm corners, TCP frame (scenes.robot.panda).
CORNERS = np.array(
    [[sx * 0.011, sy * 0.06, 0.011] for sx in (-1, 1) for sy in (-1, 1)]
    + [[sx * 0.025, sy * 0.1, -0.045] for sx in (-1, 1) for sy in (-1, 1)]
)


class FrankaHand(Hand):
    name = "franka"
    bodies = (names.HAND, *names.FINGERS)
    corners = CORNERS

    def __init__(self, config: GraspConfig | None = None):
        self.config = config or GraspConfig()

    def grasps(self, model: ObjectModel) -> GraspSet:
        return cached_grasps(model, self.config)

    def collides(self, points_tcp: np.ndarray, clearance: float) -> np.ndarray:
        return hand_collides(points_tcp, clearance)

    def take(self, ctl: ArmController, body: str) -> None:
        if ctl.gripper(close=True) < 0.002:
            raise ControlFailure("the gripper closed on nothing")

    def release(self, ctl: ArmController) -> None:
        ctl.gripper(close=False)

    def holds(self, model: mujoco.MjModel, data: mujoco.MjData, body: str) -> bool:
        return set(names.FINGERS) <= touching(model, data, body)
