"""The embedded Franka Panda, written from Franka's published modified-DH table.

Primitive visual and collision geometry in Franka's colours, with the body,
joint, actuator, site and keyframe names of the MuJoCo Menagerie model, so
that code written for one runs on the other. `python -m scenes.robot.write`
writes it out as an MJCF file.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from scenes.robot import grasp_settings, names


@dataclass(frozen=True)
class DHRow:
    """One row of Craig's modified DH convention: a_{i-1}, d_i, alpha_{i-1}."""

    a: float
    d: float
    alpha: float
    limits: tuple[float, float] | None


PI = np.pi
PANDA_DH: tuple[DHRow, ...] = (
    DHRow(0.0, 0.333, 0.0, (-2.8973, 2.8973)),
    DHRow(0.0, 0.0, -PI / 2, (-1.7628, 1.7628)),
    DHRow(0.0, 0.316, PI / 2, (-2.8973, 2.8973)),
    DHRow(0.0825, 0.0, PI / 2, (-3.0718, -0.0698)),
    DHRow(-0.0825, 0.384, -PI / 2, (-2.8973, 2.8973)),
    DHRow(0.0, 0.0, PI / 2, (-0.0175, 3.7525)),
    DHRow(0.088, 0.0, PI / 2, (-2.8973, 2.8973)),
)
FLANGE = DHRow(0.0, 0.107, 0.0, None)
HAND_YAW = -PI / 4  # hand mounted on the flange rotated -45 degrees about z
TCP_OFFSET = 0.1034  # tool centre point past the flange
FINGER_BASE = 0.0584  # finger joints' origin past the flange
TORQUE_LIMITS = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
# Link masses (kg) of the physical arm, roughly; with gravity compensation
# they matter only for the dynamics of motion, not for holding a pose.
LINK_MASSES = (0.63, 4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74)
HAND_MASS, FINGER_MASS = 0.73, 0.015
SERVO_KP = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)

WHITE = (0.95, 0.95, 0.95, 1.0)
OFF_WHITE = (0.90, 0.92, 0.93, 1.0)
DARK = (0.25, 0.25, 0.25, 1.0)


def dh_transform(row: DHRow) -> tuple[np.ndarray, np.ndarray]:
    """Pose (pos, quat w-x-y-z) of frame i in frame i-1: RotX(alpha) TransX(a) TransZ(d)."""
    ca, sa = np.cos(row.alpha), np.sin(row.alpha)
    pos = np.array([row.a, -sa * row.d, ca * row.d])
    quat = np.array([np.cos(row.alpha / 2), np.sin(row.alpha / 2), 0.0, 0.0])
    return pos, quat


def _add_shape(
    body: mujoco.MjsBody,
    name: str,
    geom_type: mujoco.mjtGeom,
    rgba: tuple[float, ...],
    size=None,
    fromto=None,
    pos=None,
) -> None:
    """One visual geom (group 2) and one identical collision geom (group 3).

    Collision geoms have contype 2 and conaffinity 1: they touch the table and
    the objects (contype 1) but not each other, since primitive links overlap
    at the joints where the real link shells do not.
    """
    for suffix, group, contype, conaffinity in (("visual", 2, 0, 0), ("collision", 3, 2, 1)):
        geom = body.add_geom(
            name=f"{name}_{suffix}",
            type=geom_type,
            group=group,
            contype=contype,
            conaffinity=conaffinity,
            rgba=list(rgba),
        )
        if size is not None:
            geom.size = list(size) + [0.0] * (3 - len(size))
        if fromto is not None:
            geom.fromto = list(fromto)
        if pos is not None:
            geom.pos = list(pos)
        geom.density = 0.0  # masses come from LINK_MASSES, not from the primitives
    body.geoms[-1].rgba = [0.5, 0.5, 0.5, 1.0]


def _link_geometry(body: mujoco.MjsBody, index: int, next_pos: np.ndarray) -> None:
    """A joint housing around the link's own z (its joint axis) and a strut to the next joint."""
    radius = 0.06 if index <= 4 else 0.05
    cyl, cap = mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE
    if index == 0:
        _add_shape(body, "link0_base", cyl, OFF_WHITE, size=(0.075,), fromto=(0, 0, 0, 0, 0, 0.12))
        _add_shape(body, "link0_column", cyl, WHITE, size=(0.06,), fromto=(0, 0, 0.12, 0, 0, 0.24))
        return
    half = 0.065 if index <= 4 else 0.055
    colour = DARK if index in (1, 7) else WHITE
    _add_shape(
        body, f"link{index}_joint", cyl, colour, size=(radius,), fromto=(0, 0, -half, 0, 0, half)
    )
    if index == 1:  # the shoulder column turns with joint 1, down to the base
        _add_shape(
            body,
            "link1_column",
            cyl,
            WHITE,
            size=(radius,),
            fromto=(0, 0, -0.333 + 0.24, 0, 0, -half),
        )
    if np.linalg.norm(next_pos) > 1e-6:
        _add_shape(
            body,
            f"link{index}_strut",
            cap,
            WHITE,
            size=(radius * 0.85,),
            fromto=(0, 0, 0, *next_pos),
        )


def _add_hand(flange: mujoco.MjsBody) -> None:
    hand = flange.add_body(
        name=names.HAND,
        pos=[0.0, 0.0, FLANGE.d],
        quat=[np.cos(HAND_YAW / 2), 0.0, 0.0, np.sin(HAND_YAW / 2)],
        mass=HAND_MASS,
        ipos=[0.0, 0.0, 0.03],
        inertia=[0.001, 0.0025, 0.0017],
    )
    box = mujoco.mjtGeom.mjGEOM_BOX
    _add_shape(hand, "hand_body", box, OFF_WHITE, size=(0.025, 0.1, 0.029), pos=(0, 0, 0.029))
    _add_shape(
        hand,
        "hand_mount",
        mujoco.mjtGeom.mjGEOM_CYLINDER,
        DARK,
        size=(0.045, 0.005),
        pos=(0, 0, 0.0),
    )
    hand.add_site(
        name=names.TCP_SITE,
        pos=[0.0, 0.0, TCP_OFFSET],
        size=[0.01, 0, 0],
        rgba=[1, 0, 0, 1],
        group=1,
    )
    for finger, joint, quat in (
        (names.FINGERS[0], names.FINGER_JOINTS[0], [1, 0, 0, 0]),
        (names.FINGERS[1], names.FINGER_JOINTS[1], [0, 0, 0, 1]),
    ):
        body = hand.add_body(
            name=finger,
            pos=[0.0, 0.0, FINGER_BASE],
            quat=quat,
            mass=FINGER_MASS,
            ipos=[0, 0.012, 0.028],
            inertia=[2.4e-6, 2.4e-6, 7.5e-7],
        )
        body.add_joint(
            name=joint,
            type=mujoco.mjtJoint.mjJNT_SLIDE,
            axis=[0, 1, 0],
            range=[0.0, names.FINGER_OPEN],
            armature=0.1,
            damping=1.0,
        )
        # The finger's inner face lies on its joint's y = 0 plane, so the
        # opening between the pads is exactly the sum of the two joint values.
        _add_shape(
            body,
            f"{finger}_body",
            box,
            OFF_WHITE,
            size=(0.0105, 0.008, 0.028),
            pos=(0, 0.012, 0.028),
        )
        _add_shape(
            body,
            f"{finger}_pad",
            box,
            DARK,
            size=(0.009, 0.002, 0.011),
            pos=(0, 0.002, TCP_OFFSET - FINGER_BASE),
        )


def build_panda_spec() -> mujoco.MjSpec:
    """The embedded Panda as an MjSpec, base at the origin, with grasp settings applied."""
    spec = mujoco.MjSpec()
    spec.modelname = "panda"
    spec.compiler.degree = False
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    parent = spec.worldbody.add_body(
        name="link0", mass=LINK_MASSES[0], ipos=[-0.04, 0, 0.05], inertia=[0.0032, 0.0039, 0.0043]
    )
    rows = list(PANDA_DH) + [FLANGE]
    _link_geometry(parent, 0, dh_transform(rows[0])[0])
    for i, row in enumerate(PANDA_DH, start=1):
        pos, quat = dh_transform(row)
        r = 0.06 if i <= 4 else 0.05
        m = LINK_MASSES[i]
        body = parent.add_body(
            name=f"link{i}",
            pos=pos.tolist(),
            quat=quat.tolist(),
            mass=m,
            ipos=[0, 0, 0],
            inertia=[m * r * r / 2 + 0.01] * 3,
        )
        body.add_joint(
            name=f"joint{i}",
            type=mujoco.mjtJoint.mjJNT_HINGE,
            axis=[0, 0, 1],
            range=list(row.limits),
            armature=0.1,
            damping=1.0,
        )
        _link_geometry(body, i, dh_transform(rows[i])[0])
        parent = body
    _add_hand(parent)

    tendon = spec.add_tendon(name=names.FINGER_TENDON)
    for joint in names.FINGER_JOINTS:
        tendon.wrap_joint(joint, 0.5)
    spec.add_equality(
        type=mujoco.mjtEq.mjEQ_JOINT,
        name1=names.FINGER_JOINTS[0],
        name2=names.FINGER_JOINTS[1],
        solimp=[0.95, 0.99, 0.001, 0.5, 2],
        solref=[0.005, 1],
    )
    for i, (kp, tau) in enumerate(zip(SERVO_KP, TORQUE_LIMITS, strict=True)):
        lo, hi = PANDA_DH[i].limits
        spec.add_actuator(
            name=names.ARM_ACTUATORS[i],
            target=names.ARM_JOINTS[i],
            trntype=mujoco.mjtTrn.mjTRN_JOINT,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
            gainprm=[kp] + [0] * 9,
            biasprm=[0, -kp, -kp / 10] + [0] * 7,
            ctrlrange=[lo, hi],
            forcerange=[-tau, tau],
        )
    spec.add_actuator(
        name=names.GRIPPER_ACTUATOR,
        target=names.FINGER_TENDON,
        trntype=mujoco.mjtTrn.mjTRN_TENDON,
        biastype=mujoco.mjtBias.mjBIAS_AFFINE,
        gainprm=[1.0] + [0] * 9,
        biasprm=[0, -1, -1] + [0] * 7,
        ctrlrange=[0, names.GRIPPER_CTRL_OPEN],
    )
    grasp_settings.apply(spec)
    qpos = np.concatenate([names.HOME_ARM_QPOS, [names.FINGER_OPEN] * 2])
    ctrl = np.concatenate([names.HOME_ARM_QPOS, [names.GRIPPER_CTRL_OPEN]])
    spec.add_key(name=names.HOME_KEY, qpos=qpos.tolist(), ctrl=ctrl.tolist())
    return spec
