"""An RGB-D camera on the Panda's flange, as Franka setups commonly carry a RealSense D405 there:
the camera `hand_rgbd` in a housing body `hand_camera`, looking along the hand's approach.

`mount_hand_camera(spec)` takes a Panda spec (the embedded or the Menagerie model, with the
Franka hand or the vacuum cup) and mounts the camera on the flange beside the tool: off the
flange axis along the hand's x (clear of the fingers, which travel along y), its optical axis
tilted towards the axis so that it crosses it past the fingertips. Image x runs along the
fingers' travel and image y towards the axis, so the fingertips sit at the image's bottom.

The D405's figures: a 42 x 42 x 23 mm housing of 60 g; depth from 7 cm (its ideal range is 7
to 50 cm); 87 x 58 degrees of depth field of view at 16:9. The 640x480 intrinsics here (fx =
fy = 385 px, 79 x 64 degrees) are an assumed calibration of its 4:3 mode, not a factory one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from scenes.camera import CameraIntrinsics, mujoco_camera_quat
from scenes.depth_noise import DepthNoiseModel
from scenes.robot import names

DARK_GREY = (0.12, 0.12, 0.13, 1.0)


def d405_intrinsics() -> CameraIntrinsics:
    return CameraIntrinsics(width=640, height=480, fx=385.0, fy=385.0, cx=319.5, cy=239.5)


def d405_depth_noise() -> DepthNoiseModel:
    """Sub-millimetre at 7 cm, about 4 mm (RMS) at 50 cm, 0.1 mm depth units, nothing nearer
    than 7 cm."""
    return DepthNoiseModel(
        sigma_base=0.0002, sigma_quad=0.02, z0=0.07, quantum=0.0001, min_range=0.07
    )


@dataclass(frozen=True)
class HandCamera:
    """Where the camera sits on the tool's mount frame (z along the approach, y the fingers'
    travel), metres and degrees, and what it sees."""

    offset: float = 0.065  # from the flange axis, along the mount's x
    height: float = 0.02  # past the flange face
    crossing: float = 0.30  # the optical axis meets the flange axis this far past the face
    housing: tuple[float, float, float] = (0.042, 0.042, 0.023)
    mass: float = 0.06
    intrinsics: CameraIntrinsics = field(default_factory=d405_intrinsics)
    noise: DepthNoiseModel = field(default_factory=d405_depth_noise)

    def mount_pose(self) -> np.ndarray:
        """4x4 camera pose (OpenCV axes) in the tool's mount frame."""
        eye = np.array([self.offset, 0.0, self.height])
        z = np.array([0.0, 0.0, self.crossing]) - eye
        z /= np.linalg.norm(z)
        x = np.array([0.0, 1.0, 0.0])
        x -= z * (z @ x)
        x /= np.linalg.norm(x)
        pose = np.eye(4)
        pose[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
        pose[:3, 3] = eye
        return pose


DEFAULT = HandCamera()


def _tool_mount(spec: mujoco.MjSpec) -> tuple[mujoco.MjsBody, np.ndarray]:
    """The flange body and the tool's mount pose on it (the hand's or the cup's)."""
    for name in (names.HAND, names.SUCTION_TOOL):
        tool = spec.body(name)
        if tool is not None:
            pose = np.eye(4)
            mat = np.empty(9)
            mujoco.mju_quat2Mat(mat, np.asarray(tool.quat, dtype=float))
            pose[:3, :3], pose[:3, 3] = mat.reshape(3, 3), tool.pos
            return tool.parent, pose
    raise ValueError(f"the robot spec has neither {names.HAND!r} nor {names.SUCTION_TOOL!r}")


def mount_hand_camera(spec: mujoco.MjSpec, camera: HandCamera = DEFAULT) -> mujoco.MjSpec:
    """Mount the camera and its housing on the flange of a Panda spec (in place; returns it)."""
    flange, mount = _tool_mount(spec)
    cam_pose = mount @ camera.mount_pose()  # in the flange's frame
    body = flange.add_body(
        name=names.HAND_CAMERA_BODY,
        pos=cam_pose[:3, 3].tolist(),
        quat=mujoco_camera_quat(cam_pose).tolist(),  # the body's axes are the camera's
        mass=camera.mass,
        inertia=[camera.mass * 0.042**2 / 6] * 3,
        gravcomp=1.0,  # as the hand: the position servos would sag under it
    )
    half = [s / 2 for s in camera.housing]
    # MuJoCo's camera looks along its body's -z: the housing lies behind the lens, along +z.
    for suffix, group, contype, conaffinity in (("visual", 2, 0, 0), ("collision", 3, 2, 1)):
        body.add_geom(
            name=f"hand_camera_{suffix}",
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=half,
            pos=[0.0, 0.0, half[2]],
            group=group,
            contype=contype,
            conaffinity=conaffinity,
            rgba=list(DARK_GREY),
            density=0.0,
        )
    cam = body.add_camera(name=names.HAND_CAMERA, pos=[0.0, 0.0, 0.0], quat=[1.0, 0, 0, 0])
    camera.intrinsics.apply_to(cam)
    return spec
