"""The Franka hand: a parallel-jaw gripper whose antipodal grasps come from
`grasp_demo.planning.grasps`."""

from __future__ import annotations

import mujoco
import numpy as np

from grasp_demo.control.controller import ArmController, ControlFailure
from grasp_demo.hands.base import Hand, gravity_twist, touching
from grasp_demo.planning.grasps import GraspConfig, GraspSet, cached_grasps, hand_collides
from scenes.objects.model import ObjectModel
from scenes.robot import names

# The open hand's fingertips and palm corners, TCP frame (scenes.robot.panda).
CORNERS = np.array(
    [[sx * 0.011, sy * 0.06, 0.011] for sx in (-1, 1) for sy in (-1, 1)]
    + [[sx * 0.025, sy * 0.1, -0.045] for sx in (-1, 1) for sy in (-1, 1)]
)

# The most torque the weight may put about the closing axis, N m. On the tuning seeds (0-29,
# oracle poses) a mustard bottle held by its cap at 0.50-0.52 N m was lifted every time, a
# bleach bottle held by its cap at 1.26-1.41 N m swung down and rose 7 cm every time.
MAX_TWIST = 0.8


class FrankaHand(Hand):
    name = "franka"
    bodies = (names.HAND, *names.FINGERS)
    corners = CORNERS
    # The fingertips pass beside the object, below the grasp: they must not scrape the table.
    table_clearance = 0.004

    def __init__(self, config: GraspConfig | None = None, max_twist: float = MAX_TWIST):
        self.config = config or GraspConfig()
        self.max_twist = max_twist

    def grasps(self, model: ObjectModel) -> GraspSet:
        return cached_grasps(model, self.config)

    def twist(self, world: np.ndarray, model: ObjectModel, pose: np.ndarray) -> np.ndarray:
        """About the closing axis (the TCP's y), where only the pads' torsional friction holds
        the object: held far from its centre of mass it swings down between the fingers."""
        return gravity_twist(world, model, pose, axis=1)

    def can_hold(self, world: np.ndarray, model: ObjectModel, pose: np.ndarray) -> np.ndarray:
        return self.twist(world, model, pose) <= self.max_twist

    def collides(self, points_tcp: np.ndarray, clearance: float, margin: float = 0.0) -> np.ndarray:
        return hand_collides(points_tcp, clearance, margin=margin)

    def take(self, ctl: ArmController, body: str) -> None:
        if ctl.gripper(close=True) < 0.002:
            raise ControlFailure("the gripper closed on nothing")

    def release(self, ctl: ArmController) -> None:
        ctl.gripper(close=False)

    def holds(self, model: mujoco.MjModel, data: mujoco.MjData, body: str) -> bool:
        return set(names.FINGERS) <= touching(model, data, body)
