"""Grasp planning in the world: candidates moved by the estimated pose, filtered for collisions
with the table and the other objects and for reach (mink IK), the best one turned into a plan.

The plan is pre-grasp (the grasp backed off along its approach), grasp, close, and lift.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from grasp_demo.control.controller import (
    WRIST_BODIES,
    collision_geoms,
    hand_collision_geoms,
    present,
)
from grasp_demo.hands import FrankaHand, Hand
from grasp_demo.planning.grasps import GraspSet
from scenes.objects.model import ObjectModel
from scenes.profiling import phase, timed
from scenes.robot import names
from scenes.ycb_table import TABLE_GEOM


@dataclass(frozen=True)
class PlannerConfig:
    approach_offset: float = 0.10  # pre-grasp distance back along the approach, metres
    lift_height: float = 0.15
    max_tilt_deg: float = 100.0  # approach at most this far from straight down (90 = side)
    collision_candidates: int = 150  # best-ranked candidates checked against other objects
    ik_candidates: int = 25  # best collision-free candidates checked for reach, in order
    ik_iterations: int = 150
    ik_tolerance: tuple[float, float] = (0.003, np.radians(2.0))  # metres, radians
    joint_margin: float = 0.1  # radians kept from every joint limit, so the path can be tracked
    # The tool and the wrist at the planned configurations stay this far from the table and the
    # objects whose poses are known: the controller's IK keeps 5 mm from them on its way, so a
    # plan nearer than that is never reached.
    arm_clearance: float = 0.006
    # The hand passes at least this far from the other objects' points: the controller's IK
    # keeps 5 mm from their collision shapes on the way in and stalls a plan that comes nearer;
    # 2 mm more for the points' spacing and for the shapes' hulls standing off the mesh.
    obstacle_clearance: float = 0.007
    # After a failed attempt the candidates like it are not tried either (`like_tried`).
    retry_distance: float = 0.03  # metres
    retry_angle: float = 30.0  # degrees


@dataclass(frozen=True)
class GraspPlan:
    grasp: np.ndarray  # 4x4 world pose of the TCP at the grasp
    pregrasp: np.ndarray
    lift: np.ndarray
    width: float
    score: float
    index: int  # the candidate's index in its GraspSet


@dataclass(frozen=True)
class Obstacle:
    """What the hand must not touch: an object's model points posed in the world, and where its
    pose is known, its body in the model and that pose (for the arm's own clearance)."""

    name: str
    points_world: np.ndarray
    body: str | None = None
    pose: np.ndarray | None = None


HOME_X = np.array([0.0, 1.0, 0.0])  # the TCP's x axis at the home pose points along +y


def check_pose(pose: np.ndarray) -> None:
    """Raise ValueError unless `pose` is a rigid transform (its rotation proper and orthonormal):
    a mirror image turns the hand into a nonsense orientation that the IK still follows."""
    R = np.asarray(pose)[:3, :3]
    if not np.allclose(R.T @ R, np.eye(3), atol=1e-4) or np.linalg.det(R) < 0:
        raise ValueError(
            f"the object pose is not a rotation and a translation (det {np.linalg.det(R):.3f}): "
            "a pose source must return proper rotations, never a mirror image"
        )


def like_tried(
    poses: np.ndarray, tried: list[int], cfg: PlannerConfig, axisymmetric: bool = False
) -> np.ndarray:
    """(K,) the candidates (K, 4, 4 TCP poses in the object frame) that are a tried one or
    like it: within `retry_distance` of it, approaching within `retry_angle` of its approach
    and, for a hand with jaws, closing within `retry_angle` of its closing axis (either way).
    The best-ranked candidates come in families a millimetre apart, and what failed one (an
    unseen neighbour in the fingers' way, a slippery pair of faces) fails its family too."""
    near = np.zeros(len(poses), bool)
    if not tried:
        return near
    cos = np.cos(np.radians(cfg.retry_angle))
    for t in tried:
        ref = poses[t]
        like = np.linalg.norm(poses[:, :3, 3] - ref[:3, 3], axis=1) < cfg.retry_distance
        like &= poses[:, :3, 2] @ ref[:3, 2] > cos
        if not axisymmetric:
            like &= np.abs(poses[:, :3, 1] @ ref[:3, 1]) > cos
        near |= like
    near[tried] = True
    return near


def candidates_in_world(
    grasps: GraspSet, object_pose: np.ndarray, axisymmetric: bool = False
) -> np.ndarray:
    """(K, 4, 4) world TCP poses, each turned about its approach to keep the hand closer to its
    home orientation (joint 7 turns less): by 180 degrees, which leaves a parallel-jaw grasp the
    same, or for an axisymmetric hand (the cup) by whatever angle brings x nearest home."""
    check_pose(object_pose)
    world = object_pose[None] @ grasps.poses
    if axisymmetric and len(world):
        z = world[:, :3, 2]
        x = HOME_X - (z @ HOME_X)[:, None] * z
        norm = np.linalg.norm(x, axis=1)
        turn = norm > 1e-3  # an approach along home x keeps its own turn
        x[turn] /= norm[turn, None]
        world[turn, :3, 0] = x[turn]
        world[turn, :3, 1] = np.cross(z[turn], x[turn])
        return world
    flip = world[:, :3, 0] @ HOME_X < 0
    world[flip, :3, 0] *= -1
    world[flip, :3, 1] *= -1
    return world


def _lowest_corner(T: np.ndarray, corners: np.ndarray) -> np.ndarray:
    """(K,) height of the lowest of the hand's corners (TCP frame) at the poses (K, 4, 4)."""
    return (np.einsum("kij,nj->kni", T[:, :3, :3], corners) + T[:, None, :3, 3])[..., 2].min(1)


class GraspPlanner:
    def __init__(
        self,
        model: mujoco.MjModel,
        table_z: float,
        config: PlannerConfig = PlannerConfig(),
        hand: Hand | None = None,
    ):
        self.model, self.table_z, self.cfg = model, table_z, config
        self.hand = hand or FrankaHand()
        self.configuration = mink.Configuration(model)
        self.task = mink.FrameTask(
            names.TCP_SITE, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1e-3
        )
        self.posture = mink.PostureTask(model, cost=1e-3)
        self.limits = [mink.ConfigurationLimit(model)]
        frozen = [
            d
            for j in range(model.njnt)
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
            for d in range(model.jnt_dofadr[j], model.jnt_dofadr[j] + 6)
        ]
        self.constraints = [mink.DofFreezingTask(model, dof_indices=frozen)] if frozen else []
        self.arm_joints = np.array([model.joint(j).id for j in names.ARM_JOINTS])
        self.arm_qpos = model.jnt_qposadr[self.arm_joints]
        table = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, TABLE_GEOM)
        self.table_geom = table if table >= 0 else None
        self.hand_geoms = hand_collision_geoms(model)
        self.wrist_geoms = collision_geoms(model, WRIST_BODIES)
        # What must clear the table at the grasp itself: not the fingers or the cup, which
        # reach down to it by design (their corners are checked), but the camera's housing
        # beside them and the wrist (the controller does not keep them off the table on the
        # way in, and a housing on the table stalls the arm short of the grasp).
        camera = present(model, (names.HAND_CAMERA_BODY,))
        self.above_table_geoms = collision_geoms(model, camera + WRIST_BODIES)
        self._posed = mujoco.MjData(model)  # scratch for the configurations checked
        self._geoms_of: dict[str, list[int]] = {}  # each object body's collision geoms

    def _configure(self, q: np.ndarray) -> mujoco.MjData:
        d = self._posed
        if q.shape != d.qpos.shape or not np.all(np.isfinite(q)):
            raise ValueError(f"a configuration of {d.qpos.shape[0]} finite joint values, got {q}")
        d.qpos[:] = q
        return d

    def clear_of_table(self, q: np.ndarray, geoms: list[int] | None = None) -> bool:
        """Whether `geoms` (default: the tool and the wrist) at configuration `q` (nq,) keep
        `arm_clearance` from the table (a world without a table: always)."""
        if self.table_geom is None:
            return True
        d, gap = self._configure(q), self.cfg.arm_clearance
        mujoco.mj_kinematics(self.model, d)
        return all(
            mujoco.mj_geomDistance(self.model, d, g, self.table_geom, gap, None) >= gap
            for g in (self.hand_geoms if geoms is None else geoms)
        )

    def clear_of_objects(
        self, q: np.ndarray, robot_geoms: list[int], placed: list[tuple[str, np.ndarray]]
    ) -> bool:
        """Whether `robot_geoms` at configuration `q` (nq,) keep `arm_clearance` from each
        object body in `placed`, set at its pose (4x4: its estimate, not where it really is)."""
        d, gap = self._configure(q), self.cfg.arm_clearance
        geoms = []
        for body, pose in placed:
            bid = self.model.body(body).id
            joint = self.model.body_jntadr[bid]
            if joint < 0 or self.model.jnt_type[joint] != mujoco.mjtJoint.mjJNT_FREE:
                raise ValueError(f"{body!r} is not a free object: its pose cannot be set")
            adr = self.model.jnt_qposadr[joint]
            d.qpos[adr : adr + 3] = pose[:3, 3]
            mat = np.ascontiguousarray(pose[:3, :3], dtype=float).ravel()
            mujoco.mju_mat2Quat(d.qpos[adr + 3 : adr + 7], mat)
            if body not in self._geoms_of:
                self._geoms_of[body] = collision_geoms(self.model, (body,))
            geoms += self._geoms_of[body]
        mujoco.mj_kinematics(self.model, d)
        return all(
            mujoco.mj_geomDistance(self.model, d, r, g, gap, None) >= gap
            for r in robot_geoms
            for g in geoms
        )

    def reachable(self, q_start: np.ndarray, target: np.ndarray) -> np.ndarray | None:
        """Arm configuration that puts the TCP at `target`, or None."""
        cfgn = self.configuration
        cfgn.update(q_start)
        self.posture.set_target(q_start)
        self.task.set_target(mink.SE3.from_matrix(target))
        for _ in range(self.cfg.ik_iterations):
            err = self.task.compute_error(cfgn)
            if (
                np.linalg.norm(err[:3]) < self.cfg.ik_tolerance[0]
                and np.linalg.norm(err[3:]) < self.cfg.ik_tolerance[1]
            ):
                q = cfgn.q[self.arm_qpos]
                lo, hi = self.model.jnt_range[self.arm_joints].T
                margin = self.cfg.joint_margin
                return cfgn.q.copy() if np.all((q > lo + margin) & (q < hi - margin)) else None
            try:
                with phase("IK (planner)"):
                    v = mink.solve_ik(
                        cfgn,
                        [self.task, self.posture],
                        0.05,
                        "daqp",
                        damping=1e-3,
                        limits=self.limits,
                        constraints=self.constraints,
                    )
            except mink.NoSolutionFound:
                return None  # no motion satisfies the limits from here: not reachable
            cfgn.integrate_inplace(v, 0.05)
        return None

    def _drop_colliding(
        self,
        world: np.ndarray,
        ok: np.ndarray,
        rank: np.ndarray,
        obstacles: list[Obstacle],
        reasons: dict[str, int],
    ) -> None:
        """Clear `ok` (K,) in place for the best-ranked candidates whose hand would pass within
        `obstacle_clearance` of another object, and for those below the best
        `collision_candidates` (not examined: only the best-ranked are worth the checks)."""
        checked = 0
        obstacle_points = [
            (o.name, o.points_world[:: max(1, len(o.points_world) // 1500)]) for o in obstacles
        ]
        for k in np.argsort(rank)[::-1]:
            if not ok[k]:
                continue
            if checked >= self.cfg.collision_candidates:
                ok[k] = False
                continue
            checked += 1
            for name, pts in obstacle_points:
                local = (pts - world[k][:3, 3]) @ world[k][:3, :3]
                if self.hand.collides(
                    local[None], self.cfg.approach_offset, self.cfg.obstacle_clearance
                )[0]:
                    ok[k] = False
                    reasons[f"hits {name}"] = reasons.get(f"hits {name}", 0) + 1
                    break

    def _arm_reaches(
        self,
        q_start: np.ndarray,
        pre: np.ndarray,
        grasp: np.ndarray,
        target: list[tuple[str, np.ndarray]],
        others: list[tuple[str, np.ndarray]],
    ) -> tuple[np.ndarray | None, str]:
        """The pre-grasp's configuration and "ok", or None and what stops the arm: the
        controller keeps the tool and the wrist off the table and every object on the way to
        the pre-grasp, and off the others on the way in (not the wrist off the target: it does
        not know it is there), so a plan that needs them nearer stalls."""
        q_pre = self.reachable(q_start, pre)
        if q_pre is None:
            return None, "unreachable"
        if not self.clear_of_table(q_pre):
            return None, "on the table"
        if not self.clear_of_objects(q_pre, self.hand_geoms, target):
            return None, "on the object"
        if not self.clear_of_objects(q_pre, self.hand_geoms, others):
            return None, "on a neighbour"
        q_grasp = self.reachable(q_pre, grasp)
        if q_grasp is None:
            return None, "unreachable"
        if not self.clear_of_table(q_grasp, self.above_table_geoms):
            return None, "on the table"
        if not self.clear_of_objects(q_grasp, self.wrist_geoms, target):
            return None, "on the object"
        if not self.clear_of_objects(q_grasp, self.hand_geoms, others):
            return None, "on a neighbour"
        return q_pre, "ok"

    @timed("planning")
    def plan(
        self,
        grasps: GraspSet,
        object_pose: np.ndarray,
        obstacles: list[Obstacle],
        q_start: np.ndarray,
        exclude: frozenset[int] = frozenset(),
        allowed: Callable[[np.ndarray], np.ndarray] | None = None,
        obj: ObjectModel | None = None,
        body: str | None = None,
    ) -> tuple[GraspPlan | None, str]:
        """The best feasible plan, or None and the reason none was found; candidates in
        `exclude` (indices in `grasps`: those that already failed) are not planned again,
        where `allowed` is given only those it marks are (the grasps that hold whichever pose
        hypothesis is right; it is handed the (K,) mask of the candidates that passed the
        cheaper tests before it, and asked about those alone), where `obj` is given only those
        from which the hand can carry its weight, and where `body` (the object's body in the
        model) is given only those at which the wrist keeps clear of the object."""
        if not grasps.feasible:
            return None, "no feasible grasp for this object"
        hand = self.hand
        world = candidates_in_world(grasps, object_pose, hand.axisymmetric)
        down = -world[:, 2, 2]  # cos of the approach's angle from straight down
        ok = down >= np.cos(np.radians(self.cfg.max_tilt_deg))
        reasons = {"approach from below": int((~ok).sum())}
        pregrasps = world.copy()
        pregrasps[:, :3, 3] -= self.cfg.approach_offset * world[:, :3, 2]
        lowest = np.minimum(
            _lowest_corner(world, hand.corners), _lowest_corner(pregrasps, hand.corners)
        )
        on_table = ok & (lowest < self.table_z + hand.table_clearance)
        reasons["table"] = int(on_table.sum())
        ok &= ~on_table
        if obj is not None:
            heavy = ok & ~hand.can_hold(world, obj, object_pose)
            reasons["too heavy for the hand there"] = int(heavy.sum())
            ok &= ~heavy
        if allowed is not None:
            robust = allowed(ok) & ok
            reasons["depends on which pose is right"] = int((ok & ~robust).sum())
            ok = robust
        if exclude:
            tried = like_tried(grasps.poses, sorted(exclude), self.cfg, hand.axisymmetric)
            reasons["tried before, or like it"] = int((ok & tried).sum())
            ok &= ~tried
        rank = grasps.scores * (0.5 + 0.5 * np.clip(down, 0, 1))
        if grasps.held is not None:  # expected robustness: what held before, more likely again
            rank = rank * grasps.held
        self._drop_colliding(world, ok, rank, obstacles, reasons)
        if not ok.any():
            return None, "no collision-free grasp (" + ", ".join(
                f"{k}: {v}" for k, v in reasons.items() if v
            ) + ")"
        # Prefer robust grasps from above: they need the least of the arm.
        order = [k for k in np.argsort(rank)[::-1] if ok[k]][: self.cfg.ik_candidates]
        target = [(body, object_pose)] if body is not None else []
        others = [(o.body, o.pose) for o in obstacles if o.body is not None and o.pose is not None]
        arm: dict[str, int] = {}
        for k in order:
            q_pre, why = self._arm_reaches(q_start, pregrasps[k], world[k], target, others)
            if q_pre is None:
                arm[why] = arm.get(why, 0) + 1
                continue
            lift = world[k].copy()
            lift[2, 3] += self.cfg.lift_height
            if self.reachable(q_pre, lift) is None:
                continue
            return GraspPlan(
                world[k],
                pregrasps[k],
                lift,
                float(grasps.widths[k]),
                float(grasps.scores[k]),
                int(k),
            ), "ok"
        why = ", ".join(f"{v} put the arm {k}" for k, v in arm.items() if k != "unreachable")
        return None, f"none of the {len(order)} best collision-free grasps is reachable" + (
            f" ({why})" if why else ""
        )
