"""Pinhole intrinsics, camera poses in the OpenCV convention, and their MuJoCo equivalents.

Camera frames here follow OpenCV and BOP: x right, y down, z forward. MuJoCo's
camera looks along its -z with y up; `MJ_FROM_CV` converts between the two.
Pixel coordinates are pixel indices: the centre of the top-left pixel is (0, 0).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

MJ_FROM_CV = np.diag([1.0, -1.0, -1.0])  # rotation taking OpenCV camera axes to MuJoCo's


@dataclass(frozen=True)
class CameraIntrinsics:
    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def realsense_d435(cls) -> CameraIntrinsics:
        """The D435's colour stream at 640x480 (a typical factory calibration)."""
        return cls(width=640, height=480, fx=615.4, fy=615.7, cx=320.8, cy=238.9)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    def apply_to(self, camera: mujoco.MjsCamera) -> None:
        """Configure a MuJoCo camera so that it renders with exactly these intrinsics."""
        pitch = 3e-6  # any pixel pitch: MuJoCo only uses it to convert back to pixels
        camera.resolution = [self.width, self.height]
        camera.sensor_size = [self.width * pitch, self.height * pitch]
        camera.focal_pixel = [self.fx, self.fy]
        # MuJoCo measures the principal point as an offset from the image centre,
        # positive towards the left and the top (checked in tests/test_camera.py).
        camera.principal_pixel = [
            (self.width - 1) / 2 - self.cx,
            (self.height - 1) / 2 - self.cy,
        ]

    def project(self, points_cam: np.ndarray) -> np.ndarray:
        """(N, 3) points in the OpenCV camera frame -> (N, 2) pixel coordinates."""
        z = points_cam[:, 2:3]
        return np.hstack(
            [self.fx * points_cam[:, :1] / z + self.cx, self.fy * points_cam[:, 1:2] / z + self.cy]
        )

    def backproject(self, depth: np.ndarray) -> np.ndarray:
        """(H, W) z-depth in metres -> (H, W, 3) points in the OpenCV camera frame."""
        v, u = np.indices(depth.shape, dtype=np.float64)
        x = (u - self.cx) / self.fx * depth
        y = (v - self.cy) / self.fy * depth
        return np.stack([x, y, depth.astype(np.float64)], axis=-1)


def look_at(eye: np.ndarray, target: np.ndarray, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """4x4 camera-to-world pose (OpenCV axes) of a camera at `eye` looking at `target`."""
    eye, target, up = (np.asarray(a, dtype=float) for a in (eye, target, up))
    z = target - eye
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    pose = np.eye(4)
    pose[:3, :3] = np.stack([x, y, z], axis=1)
    pose[:3, 3] = eye
    return pose


def mujoco_camera_quat(cam_to_world: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) orientation of a camera whose OpenCV pose is `cam_to_world`."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, (cam_to_world[:3, :3] @ MJ_FROM_CV).ravel())
    return quat


def add_camera(
    body: mujoco.MjsBody, name: str, cam_to_world: np.ndarray, intrinsics: CameraIntrinsics
) -> mujoco.MjsCamera:
    """A camera on `body` (the world body: `cam_to_world` is its OpenCV pose in the world) that
    renders with exactly `intrinsics`."""
    cam = body.add_camera(
        name=name, pos=cam_to_world[:3, 3].tolist(), quat=mujoco_camera_quat(cam_to_world).tolist()
    )
    intrinsics.apply_to(cam)
    return cam
