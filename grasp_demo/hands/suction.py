"""The vacuum cup (`scenes.robot.suction_cup`): suction points from
`grasp_demo.planning.suction_grasps`, a load check against the cup's pull, and a seal check
before the lift."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from grasp_demo.control.controller import ArmController, ControlFailure
from grasp_demo.hands.base import GRAVITY, Hand, centre_of_mass
from grasp_demo.planning.grasps import GraspSet
from grasp_demo.planning.suction_grasps import SuctionConfig, cached_suction_grasps, cup_collides
from scenes.objects.model import ObjectModel
from scenes.robot import names
from scenes.robot.suction_cup import DEFAULT as CUP
from scenes.robot.suction_cup import SuctionCup


@dataclass(frozen=True)
class SuctionHandConfig:
    cup: SuctionCup = CUP
    candidates: SuctionConfig = SuctionConfig()
    safety: float = 2.0  # the load may use at most 1/safety of the pull
    friction: float = 0.8  # lip on the object, for loads along the surface (below the model's)
    seal_share: float = 0.75  # sealed when at least this share of the rim lies on the object
    settle: float = 0.3  # seconds the vacuum takes to build up
    reach: float = 0.015  # metres the guarded move may go past the grasp to find the surface


class SuctionHand(Hand):
    name = "suction"
    bodies = (names.SUCTION_CUP, names.SUCTION_TOOL)
    axisymmetric = True
    stops_on_contact = True
    # The cup's face rests on the object, which rests on the table: a face down to a millimetre
    # above the table lies on the object (the upright bowl's inside bottom is 4 mm up), and only
    # the object's own underside is lower.
    table_clearance = 0.001

    def __init__(self, config: SuctionHandConfig | None = None):
        self.config = config = config or SuctionHandConfig()
        cup = config.cup
        phi = np.linspace(0, 2 * np.pi, 8, endpoint=False)
        r = cup.rim_radius + cup.sphere_radius
        ring = np.stack([np.cos(phi), np.sin(phi), np.zeros_like(phi)], axis=1)
        self.corners = np.concatenate([r * ring, cup.shaft_radius * ring + [0, 0, -cup.length]])

    def grasps(self, model: ObjectModel) -> GraspSet:
        return cached_suction_grasps(model, self.config.candidates)

    def collides(self, points_tcp: np.ndarray, clearance: float, margin: float = 0.0) -> np.ndarray:
        return cup_collides(points_tcp, clearance, margin=margin)

    def can_hold(self, world: np.ndarray, model: ObjectModel, pose: np.ndarray) -> np.ndarray:
        """The weight pulling the object off the cup (along the cup's axis, and as a peeling
        moment from the centre of mass's distance to the axis) within the pull, and the weight
        along the surface within the lip's friction."""
        cfg = self.config
        weight = model.info.mass_kg * GRAVITY
        capacity = cfg.cup.pull / cfg.safety
        com = centre_of_mass(model, pose)
        axis = world[:, :3, 2]  # from the cup into the object
        off = np.linalg.norm(np.cross(com - world[:, :3, 3], axis), axis=1)
        peel = weight * np.clip(-axis[:, 2], 0, None)  # gravity along the axis, away from the cup
        shear = weight * np.sqrt(np.clip(1 - axis[:, 2] ** 2, 0, None))
        moment = weight * off / (cfg.cup.rim_radius + cfg.cup.sphere_radius)
        return (peel + moment <= capacity) & (shear <= cfg.friction * (capacity - peel))

    def sealed_share(self, model: mujoco.MjModel, data: mujoco.MjData, body: str) -> float:
        """The share of the rim's spheres over the object within the lip's reach, once one of
        them touches it (before that the lip has nothing to fold onto); 0 otherwise."""
        obj = model.body(body).id
        rim = self._rim_geoms(model)
        near, touching = set(), False
        for c in data.contact[: data.ncon]:
            for a, b in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                if a in rim and model.geom_bodyid[b] == obj:
                    near.add(a)
                    touching |= not c.exclude
        return len(near) / max(1, len(rim)) if touching else 0.0

    def _rim_geoms(self, model: mujoco.MjModel) -> frozenset[int]:
        """The rim spheres' geom ids, found once per model (the seal is checked every tick of
        the guarded approach)."""
        if getattr(self, "_rim_model", None) is not model:
            cup = model.body(names.SUCTION_CUP).id
            self._rim = frozenset(
                g
                for g in range(model.ngeom)
                if model.geom_bodyid[g] == cup and model.geom_contype[g]
            )
            self._rim_model = model
        return self._rim

    def take(self, ctl: ArmController, body: str) -> None:
        """A guarded move along the approach until the rim lies on the object (at most `reach`
        past the grasp: the pose may be a little off), then the vacuum, then the seal check."""
        cfg = self.config
        beyond = ctl.tcp_pose()
        beyond[:3, 3] += cfg.reach * beyond[:3, 2]
        ctl.move_until(
            beyond, lambda: self.sealed_share(ctl.model, ctl.data, body) >= cfg.seal_share
        )
        ctl.suction(True, cfg.settle)
        share = self.sealed_share(ctl.model, ctl.data, body)
        if share < cfg.seal_share:
            ctl.suction(False, 0.0)
            raise ControlFailure(f"no seal: {share:.0%} of the cup's rim on the object")

    def release(self, ctl: ArmController) -> None:
        ctl.suction(False, self.config.settle)

    def holds(self, model: mujoco.MjModel, data: mujoco.MjData, body: str) -> bool:
        return self.sealed_share(model, data, body) > 0.5
