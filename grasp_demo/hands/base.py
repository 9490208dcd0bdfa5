"""What a hand on the Panda's flange must offer the planner and the episode: its grasp candidates
for an object, its shape (collisions, the table), and how it takes, holds and lets go."""

from __future__ import annotations

import abc

import mujoco
import numpy as np

from grasp_demo.control.controller import ArmController
from grasp_demo.planning.grasps import GraspSet
from scenes.objects.model import ObjectModel

GRAVITY = 9.81  # m/s^2


def centre_of_mass(model: ObjectModel, pose: np.ndarray) -> np.ndarray:
    """(3,) the centre of mass of the object at `pose`, world frame."""
    return pose[:3, :3] @ model.mass_properties.com + pose[:3, 3]


def gravity_twist(world: np.ndarray, model: ObjectModel, pose: np.ndarray, axis: int) -> np.ndarray:
    """(K,) |tau . a|, N m: the torque of the object's weight W about the TCP poses' (K, 4, 4)
    column `axis` a through the TCP p, tau = (c - p) x (0, 0, -W), c the centre of mass of the
    object at `pose` (world frame)."""
    force = np.array([0.0, 0.0, -model.info.mass_kg * GRAVITY])
    tau = np.cross(centre_of_mass(model, pose) - world[:, :3, 3], force)
    return np.abs(np.einsum("ki,ki->k", tau, world[:, :3, axis]))


def touching(model: mujoco.MjModel, data: mujoco.MjData, body: str) -> set[str]:
    """The names of the bodies in contact with `body` now (not those only within a geom's
    gap, such as a surface under the vacuum cup's lip)."""
    obj = model.body(body).id
    touched = set()
    for c in data.contact[: data.ncon]:
        if c.exclude:
            continue
        b1, b2 = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
        if obj in (b1, b2):
            touched.add(model.body(b2 if b1 == obj else b1).name)
    return touched


class Hand(abc.ABC):
    """A hand: the scene builds the robot with `name` on its flange (`build_scene(hand=...)`)."""

    name: str
    bodies: tuple[str, ...]  # the robot's bodies that touch what the hand holds
    # TCP-frame points at the hand's extremities: the lowest must clear the table by
    # `table_clearance`, metres.
    corners: np.ndarray
    table_clearance: float
    # A turn about the approach changes nothing (a round cup): the planner picks the turn.
    axisymmetric: bool = False
    # The arm may stall on the object on its way to the grasp (a cup meeting its surface).
    stops_on_contact: bool = False

    @abc.abstractmethod
    def grasps(self, model: ObjectModel) -> GraspSet:
        """The candidates for this object, TCP poses in its frame, best first."""

    @abc.abstractmethod
    def collides(self, points_tcp: np.ndarray, clearance: float, margin: float = 0.0) -> np.ndarray:
        """(...,) whether the hand at a TCP pose, swept in from `clearance` back along the
        approach, would pass within `margin` of any of the points (..., N, 3) in that TCP
        frame."""

    def twist(self, world: np.ndarray, model: ObjectModel, pose: np.ndarray) -> np.ndarray:
        """(K,) the torque of the object's weight, N m, about the axis the hand holds worst at
        the world TCP poses (K, 4, 4); zeros for a hand without such an axis."""
        return np.zeros(len(world))

    def can_hold(self, world: np.ndarray, model: ObjectModel, pose: np.ndarray) -> np.ndarray:
        """(K,) whether the hand at the world TCP poses (K, 4, 4) can carry the object at `pose`
        against gravity; the candidates already account for it unless a hand says otherwise."""
        return np.ones(len(world), bool)

    @abc.abstractmethod
    def take(self, ctl: ArmController, body: str) -> None:
        """At the grasp pose: close on / attach to the object `body`; raises ControlFailure
        with the reason when the hand did not get hold of it."""

    @abc.abstractmethod
    def release(self, ctl: ArmController) -> None:
        """Let go of whatever the hand holds."""

    @abc.abstractmethod
    def holds(self, model: mujoco.MjModel, data: mujoco.MjData, body: str) -> bool:
        """Whether the hand holds the object `body` now."""

    def in_contact(self, model: mujoco.MjModel, data: mujoco.MjData, body: str) -> bool:
        """Whether any part of the hand touches the object `body`."""
        return bool(set(self.bodies) & touching(model, data, body))
