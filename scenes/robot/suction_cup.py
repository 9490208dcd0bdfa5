"""A vacuum cup on the Panda's flange in place of the Franka hand (as Franka's own vacuum gripper
replaces it), pulling through MuJoCo's adhesion actuator.

`mount_suction_cup(spec)` takes a Panda spec (the embedded or the Menagerie model), removes the
Franka hand with its fingers, finger tendon, finger coupling and gripper actuator, and mounts the
tool where the hand was: a shaft from the flange, the cup at its end (body `suction_cup`), the
tool centre point `ee_site` at the middle of the cup's face (z out of the cup, as the hand's), and
the adhesion actuator `suction` (ctrl 0 off, 1 full vacuum).

The cup's rim is a ring of small spheres: each touches the surface on its own, so the contacts
show whether the whole rim lies on the object (the seal) and the adhesion, spread over them,
pulls evenly; a single cylinder would give MuJoCo one contact and no such evidence.

A bellows cup's lip folds onto a surface that is not flat (a can lying on its side): each rim
sphere has a contact gap of `lip_reach`, so MuJoCo reports a surface within that distance as an
inactive contact (no force from the contact itself) through which the adhesion actuator pulls,
as the lip closing the last few millimetres does.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from scenes.robot import names

DARK = (0.2, 0.2, 0.22, 1.0)
CUP = (0.15, 0.35, 0.75, 1.0)


@dataclass(frozen=True)
class SuctionCup:
    """The tool's geometry and pull, metres, newtons, kilograms."""

    rim_radius: float = 0.016  # a 32 mm bellows cup
    rim_spheres: int = 8
    sphere_radius: float = 0.003
    lip_reach: float = 0.006  # metres: a 1.5-fold bellows' lip closes a gap this wide
    length: float = 0.11  # flange to the cup's face (the Franka hand's TCP is 0.1034 past it)
    shaft_radius: float = 0.02
    pull: float = 60.0  # the adhesion actuator's whole force at full vacuum
    friction: tuple[float, float, float] = (1.2, 0.02, 1e-4)  # rubber lip on cardboard and plastic
    mass: float = 0.35


DEFAULT = SuctionCup()


def rim_offsets(cup: SuctionCup = DEFAULT) -> np.ndarray:
    """(S, 3) centres of the rim's spheres in the TCP frame (z = 0 is the cup's face)."""
    phi = np.linspace(0, 2 * np.pi, cup.rim_spheres, endpoint=False)
    r = cup.rim_radius
    return np.stack(
        [r * np.cos(phi), r * np.sin(phi), np.full_like(phi, -cup.sphere_radius)], axis=1
    )


def _remove_franka_hand(spec: mujoco.MjSpec) -> tuple[mujoco.MjsBody, list, list]:
    """Delete the hand and what drives its fingers; the flange body and the hand's mount pose."""
    hand = spec.body(names.HAND)
    if hand is None:
        raise ValueError(f"the robot spec has no body {names.HAND!r} to replace")
    flange, pos, quat = hand.parent, list(hand.pos), list(hand.quat)
    for key in list(spec.keys):  # their qpos and ctrl hold the fingers; a new home replaces them
        spec.delete(key)
    act = spec.actuator(names.GRIPPER_ACTUATOR)
    if act is not None:
        spec.delete(act)
    for eq in list(spec.equalities):
        if {eq.name1, eq.name2} & set(names.FINGER_JOINTS):
            spec.delete(eq)
    tendon = spec.tendon(names.FINGER_TENDON)
    if tendon is not None:
        spec.delete(tendon)
    for exclude in list(spec.excludes):
        if {exclude.bodyname1, exclude.bodyname2} & {names.HAND, *names.FINGERS}:
            spec.delete(exclude)
    spec.delete(hand)
    return flange, pos, quat


def mount_suction_cup(spec: mujoco.MjSpec, cup: SuctionCup = DEFAULT) -> mujoco.MjSpec:
    """Replace the Franka hand of a Panda spec by the vacuum cup (in place; returns the spec)."""
    flange, pos, quat = _remove_franka_hand(spec)
    tool = flange.add_body(
        name=names.SUCTION_TOOL,
        pos=pos,
        quat=quat,
        mass=cup.mass,
        ipos=[0, 0, cup.length / 2],
        inertia=[cup.mass * cup.length**2 / 12] * 2 + [cup.mass * cup.shaft_radius**2 / 2],
        gravcomp=1.0,  # as the hand it replaces: the position servos would sag under it
    )
    cyl = mujoco.mjtGeom.mjGEOM_CYLINDER
    shaft_end = cup.length - 0.012
    for suffix, group, contype, conaffinity in (("visual", 2, 0, 0), ("collision", 3, 2, 1)):
        tool.add_geom(
            name=f"suction_shaft_{suffix}",
            type=cyl,
            fromto=[0, 0, 0, 0, 0, shaft_end],
            size=[cup.shaft_radius, 0, 0],
            group=group,
            contype=contype,
            conaffinity=conaffinity,
            rgba=list(DARK),
            density=0.0,
        )
    body = tool.add_body(name=names.SUCTION_CUP, pos=[0, 0, cup.length], mass=0.01, gravcomp=1.0)
    body.add_geom(
        name="suction_cup_visual",
        type=cyl,
        fromto=[0, 0, shaft_end - cup.length, 0, 0, -0.001],
        size=[cup.rim_radius + cup.sphere_radius, 0, 0],
        group=2,
        contype=0,
        conaffinity=0,
        rgba=list(CUP),
        density=0.0,
    )
    for k, centre in enumerate(rim_offsets(cup)):
        body.add_geom(
            name=f"suction_rim{k}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            pos=centre.tolist(),
            size=[cup.sphere_radius, 0, 0],
            group=3,
            contype=2,
            conaffinity=1,
            condim=4,
            gap=cup.lip_reach,  # reported (inactive) this far out: pulled through, not pushed
            friction=list(cup.friction),
            priority=1,  # the lip's friction wins over the object's
            rgba=list(CUP),
            density=0.0,
        )
    body.add_site(
        name=names.TCP_SITE, pos=[0, 0, 0], size=[0.008, 0, 0], rgba=[1, 0, 0, 1], group=1
    )
    spec.add_actuator(
        name=names.SUCTION_ACTUATOR,
        target=names.SUCTION_CUP,
        trntype=mujoco.mjtTrn.mjTRN_BODY,
        dyntype=mujoco.mjtDyn.mjDYN_NONE,
        gaintype=mujoco.mjtGain.mjGAIN_FIXED,
        gainprm=[cup.pull] + [0] * 9,
        ctrlrange=[0.0, 1.0],
        ctrllimited=True,
    )
    spec.add_key(
        name=names.HOME_KEY,
        qpos=names.HOME_ARM_QPOS.tolist(),
        ctrl=names.HOME_ARM_QPOS.tolist() + [0.0],
    )
    return spec
