"""Settings that let a Panda hold what it grasps, for the embedded and the Menagerie model alike.

Measured with the Menagerie model (panda.md): position servos sag ~8 mm
without gravity compensation, and the stock gripper drops a 0.37 kg can under
MuJoCo's default contacts. Elliptic cones with impratio 10, soft-rubber finger
pads (condim 4, torsional friction) and a stiffer finger servo fix both; here it is 20x
the Menagerie's, so that the heaviest objects (a 0.9 kg drill) do not twist out of the hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from scenes.robot import names


@dataclass(frozen=True)
class GraspSettings:
    impratio: float = 10.0
    pad_friction: tuple[float, float, float] = (1.5, 0.02, 1e-4)
    pad_condim: int = 4
    # Stiff pad contacts (2 timesteps) stop the creep soft contacts allow under load.
    pad_solref: tuple[float, float] = (0.004, 1.0)
    pad_solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    finger_kp: float = 2000.0  # N/m on the finger tendon (Menagerie: 100)
    finger_kv: float = 200.0
    finger_force: float = 140.0  # N on the tendon: 70 N on each finger


DEFAULT = GraspSettings()


def apply_option(spec: mujoco.MjSpec, settings: GraspSettings) -> None:
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = settings.impratio


def finger_pads(spec: mujoco.MjSpec) -> list[mujoco.MjsGeom]:
    """The fingertip collision boxes: the geoms that touch what the hand grasps."""
    pads = []
    for finger in names.FINGERS:
        for geom in spec.body(finger).geoms:
            if geom.type == mujoco.mjtGeom.mjGEOM_BOX and geom.contype | geom.conaffinity:
                pads.append(geom)
    return pads


def apply(spec: mujoco.MjSpec, settings: GraspSettings = DEFAULT) -> None:
    """Gravity compensation, contact options, finger pads and the finger servo."""
    apply_option(spec, settings)
    for body in names.GRAVCOMP_BODIES:
        spec.body(body).gravcomp = 1.0
    for pad in finger_pads(spec):
        pad.condim = settings.pad_condim
        pad.friction = list(settings.pad_friction)
        pad.solref = list(settings.pad_solref)
        pad.solimp = [*settings.pad_solimp, 0.5, 2.0]
        pad.priority = 1  # the pad's friction and stiffness win over the object's
    act = spec.actuator(names.GRIPPER_ACTUATOR)
    # ctrl 0..255 maps to a tendon target of 0..0.04 m, as in the Menagerie.
    act.gainprm[0] = settings.finger_kp * names.FINGER_OPEN / names.GRIPPER_CTRL_OPEN
    act.biasprm[:3] = [0.0, -settings.finger_kp, -settings.finger_kv]
    act.forcerange = [-settings.finger_force, settings.finger_force]
