"""Differential-IK control of the Panda with mink: smooth Cartesian paths at a fixed control rate,
driving the arm's position actuators, with limits, time-outs and failure detection.

Each control tick solves one mink QP (a FrameTask on the tool centre point, a
PostureTask towards home, configuration, velocity and collision-avoidance
limits; the objects' free joints frozen) from the *commanded* configuration,
integrates it, and sends the arm joints to the position servos.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mink
import mujoco
import numpy as np

from scenes.profiling import phase, timed
from scenes.robot import names

TickCallback = Callable[[mujoco.MjData], None]


@dataclass(frozen=True)
class ControllerConfig:
    control_dt: float = 0.02  # 50 Hz
    max_speed: float = 0.25  # m/s along a Cartesian path
    max_angular_speed: float = 1.0  # rad/s
    joint_speed: float = 1.5  # rad/s limit in the IK, per arm joint
    posture_cost: float = 1e-2
    position_tolerance: float = 0.005  # metres: reached when tracking is this good
    settle_time: float = 1.0  # seconds allowed after a path to reach its end
    gripper_time: float = 1.0  # seconds to open or close
    collision_margin: float = 0.005  # metres kept from obstacles by the IK
    solver: str = "daqp"


class ControlFailure(RuntimeError):
    """The arm could not do what it was asked: the reason is the message."""


def min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5


def interpolate(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    """Pose between 4x4 poses a and b: linear in position, geodesic in rotation."""
    Ta, Tb = mink.SE3.from_matrix(a), mink.SE3.from_matrix(b)
    delta = (Ta.inverse() @ Tb).log()
    return (Ta @ mink.SE3.exp(delta * s)).as_matrix()


def _find(model: mujoco.MjModel, kind: mujoco.mjtObj, name: str) -> int | None:
    i = mujoco.mj_name2id(model, kind, name)
    return None if i < 0 else i


def collision_geoms(model: mujoco.MjModel, bodies: tuple[str, ...]) -> list[int]:
    """The geoms of these bodies (the robot's links, an object) that take part in contacts."""
    ids = []
    for b in bodies:
        bid = model.body(b).id
        ids += [
            g
            for g in range(model.ngeom)
            if model.geom_bodyid[g] == bid and (model.geom_contype[g] or model.geom_conaffinity[g])
        ]
    return ids


# The tool on the flange (whichever hand is mounted) and the wrist behind it: what the IK keeps
# away from obstacles, and what the planner checks against the table.
TOOL_BODIES = (
    names.HAND,
    *names.FINGERS,
    names.SUCTION_TOOL,
    names.SUCTION_CUP,
    names.HAND_CAMERA_BODY,  # the camera's housing beside the tool
)
WRIST_BODIES = ("link7", "link6")


def present(model: mujoco.MjModel, bodies: tuple[str, ...]) -> tuple[str, ...]:
    """Those of `bodies` this model has (the tools and the camera differ from model to model)."""
    return tuple(b for b in bodies if _find(model, mujoco.mjtObj.mjOBJ_BODY, b) is not None)


def hand_collision_geoms(model: mujoco.MjModel) -> list[int]:
    """The collision geoms of the mounted tool and of the wrist links."""
    return collision_geoms(model, present(model, TOOL_BODIES) + WRIST_BODIES)


class ArmController:
    def __init__(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        config: ControllerConfig = ControllerConfig(),
        on_tick: TickCallback | None = None,
    ):
        self.model, self.data, self.cfg = model, data, config
        self.on_tick = on_tick
        self.substeps = max(1, int(round(config.control_dt / model.opt.timestep)))
        self.arm_qpos = np.array([model.jnt_qposadr[model.joint(j).id] for j in names.ARM_JOINTS])
        self.arm_act = np.array([model.actuator(a).id for a in names.ARM_ACTUATORS])
        # The vacuum cup has no fingers: no gripper actuator, no finger joints.
        self.gripper_act = _find(model, mujoco.mjtObj.mjOBJ_ACTUATOR, names.GRIPPER_ACTUATOR)
        self.suction_act = _find(model, mujoco.mjtObj.mjOBJ_ACTUATOR, names.SUCTION_ACTUATOR)
        self.finger_qpos = np.array(
            [
                model.jnt_qposadr[j]
                for j in (_find(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names.FINGER_JOINTS)
                if j is not None
            ],
            int,
        )
        self.configuration = mink.Configuration(model)
        self.tcp_task = mink.FrameTask(
            names.TCP_SITE, "site", position_cost=1.0, orientation_cost=1.0, lm_damping=1e-3
        )
        self.posture = mink.PostureTask(model, cost=config.posture_cost)
        q_home = data.qpos.copy()
        q_home[self.arm_qpos] = names.HOME_ARM_QPOS
        self.posture.set_target(q_home)
        frozen = [
            d
            for j in range(model.njnt)
            if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE
            for d in range(model.jnt_dofadr[j], model.jnt_dofadr[j] + 6)
        ]
        self.constraints = [mink.DofFreezingTask(model, dof_indices=frozen)] if frozen else []
        self.base_limits = [
            mink.ConfigurationLimit(model),
            mink.VelocityLimit(model, {j: config.joint_speed for j in names.ARM_JOINTS}),
        ]
        self.limits = list(self.base_limits)
        self.q_cmd = data.qpos.copy()
        self.hand_geoms = hand_collision_geoms(model)

    # --- collision avoidance ------------------------------------------------------------
    def avoid(self, obstacle_geoms: list[int]) -> None:
        """Keep the hand and wrist away from these geoms (the table, objects not grasped)."""
        self.limits = list(self.base_limits)
        if obstacle_geoms:
            self.limits.append(
                mink.CollisionAvoidanceLimit(
                    self.model,
                    [(self.hand_geoms, obstacle_geoms)],
                    minimum_distance_from_collisions=self.cfg.collision_margin,
                    collision_detection_distance=0.05,
                )
            )

    # --- state ----------------------------------------------------------------------------
    def tcp_pose(self) -> np.ndarray:
        site = self.data.site(names.TCP_SITE)
        T = np.eye(4)
        T[:3, :3] = site.xmat.reshape(3, 3)
        T[:3, 3] = site.xpos
        return T

    def finger_opening(self) -> float:
        """The opening between the fingers, metres (0 for the vacuum cup)."""
        return float(self.data.qpos[self.finger_qpos].sum())

    @timed("control")
    def _tick(self, target: np.ndarray | None) -> None:
        if target is not None:
            q = self.data.qpos.copy()
            q[self.arm_qpos] = self.q_cmd[self.arm_qpos]
            q[self.finger_qpos] = self.data.qpos[self.finger_qpos]
            self.configuration.update(q)
            self.tcp_task.set_target(mink.SE3.from_matrix(target))
            try:
                with phase("IK (controller)"):
                    v = mink.solve_ik(
                        self.configuration,
                        [self.tcp_task, self.posture],
                        self.cfg.control_dt,
                        self.cfg.solver,
                        damping=1e-3,
                        limits=self.limits,
                        constraints=self.constraints,
                    )
            except mink.NoSolutionFound as exc:
                # Infeasible limits (a collision pair already inside its margin, after a wrong
                # pose pushed the hand into something) end this attempt, not the episode.
                raise ControlFailure(f"the IK found no motion within its limits ({exc})") from exc
            q_new = self.configuration.integrate(v, self.cfg.control_dt)
            self.q_cmd[self.arm_qpos] = q_new[self.arm_qpos]
        self.data.ctrl[self.arm_act] = self.q_cmd[self.arm_qpos]
        with phase("physics"):
            mujoco.mj_step(self.model, self.data, nstep=self.substeps)
        if not (np.all(np.isfinite(self.data.qpos)) and np.all(np.isfinite(self.data.qvel))):
            raise ControlFailure("physics went unstable")
        if self.on_tick is not None:
            self.on_tick(self.data)

    def hold(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.cfg.control_dt))):
            self._tick(None)

    def move_to(self, target: np.ndarray, speed: float | None = None) -> None:
        """Follow a straight min-jerk path of the TCP to `target` (4x4 world pose)."""
        start = self.tcp_pose()
        self.q_cmd[self.arm_qpos] = self.data.qpos[self.arm_qpos]
        dist = np.linalg.norm(target[:3, 3] - start[:3, 3])
        angle = np.linalg.norm(mink.SO3.from_matrix(start[:3, :3].T @ target[:3, :3]).log())
        duration = max(
            0.3,
            1.5 * dist / (speed or self.cfg.max_speed),
            1.5 * angle / self.cfg.max_angular_speed,
        )
        ticks = int(np.ceil(duration / self.cfg.control_dt))
        for k in range(1, ticks + 1):
            self._tick(interpolate(start, target, min_jerk(k / ticks)))
        for _ in range(int(self.cfg.settle_time / self.cfg.control_dt)):
            if np.linalg.norm(self.tcp_pose()[:3, 3] - target[:3, 3]) < self.cfg.position_tolerance:
                return
            self._tick(target)
        err = np.linalg.norm(self.tcp_pose()[:3, 3] - target[:3, 3])
        raise ControlFailure(f"the arm stalled {err * 1000:.0f} mm from its target")

    def move_until(self, target: np.ndarray, stop: Callable[[], bool], speed: float = 0.03) -> bool:
        """A guarded move: follow a straight path of the TCP to `target` and stop as soon as
        `stop()` holds (checked every tick); whether it did. Stalling on the way is no failure."""
        start = self.tcp_pose()
        self.q_cmd[self.arm_qpos] = self.data.qpos[self.arm_qpos]
        dist = np.linalg.norm(target[:3, 3] - start[:3, 3])
        ticks = max(1, int(np.ceil(dist / speed / self.cfg.control_dt)))
        for k in range(1, ticks + 1):
            self._tick(interpolate(start, target, k / ticks))
            if stop():
                return True
        for _ in range(int(self.cfg.settle_time / self.cfg.control_dt)):  # the servos lag
            self._tick(target)
            if stop():
                return True
        return False

    def move_joints(self, q_arm: np.ndarray, speed: float = 0.8) -> None:
        """Joint-space min-jerk move of the arm to `q_arm`: needs no IK, so it always applies."""
        start = self.data.qpos[self.arm_qpos].copy()
        duration = max(0.5, 1.5 * np.abs(q_arm - start).max() / speed)
        ticks = int(np.ceil(duration / self.cfg.control_dt))
        for k in range(1, ticks + 1):
            self.q_cmd[self.arm_qpos] = start + (q_arm - start) * min_jerk(k / ticks)
            self._tick(None)
        self.hold(0.3)

    def gripper(self, close: bool) -> float:
        """Open or close; returns the finger opening once the fingers stop, metres."""
        if self.gripper_act is None:
            raise ControlFailure("this robot has no fingers to open or close")
        self.data.ctrl[self.gripper_act] = 0.0 if close else names.GRIPPER_CTRL_OPEN
        last = self.finger_opening()
        ticks = int(self.cfg.gripper_time / self.cfg.control_dt)
        for k in range(ticks):
            self._tick(None)
            now = self.finger_opening()
            if k > 5 and abs(now - last) < 1e-5:
                break
            last = now
        return self.finger_opening()

    def suction(self, on: bool, settle: float = 0.3) -> None:
        """Switch the vacuum on (full pull) or off, then let it act for `settle` seconds."""
        if self.suction_act is None:
            raise ControlFailure("this robot has no vacuum cup")
        self.data.ctrl[self.suction_act] = 1.0 if on else 0.0
        self.hold(settle)
