"""One rendered camera frame and its ground truth, in the units and frames BOP uses."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from scenes.camera import CameraIntrinsics


@dataclass(frozen=True)
class ObjectGroundTruth:
    name: str
    obj_id: int  # the instance id in the segmentation image
    model_to_world: np.ndarray  # 4x4
    model_to_camera: np.ndarray  # 4x4, OpenCV camera axes (BOP's cam_R_m2c, cam_t_m2c)
    mask_visible: np.ndarray  # (H, W) bool
    px_count_visible: int
    bbox_visible: tuple[int, int, int, int]  # x, y, width, height; (-1,) * 4 when unseen
    px_count_all: int | None = None  # unoccluded mask size, when computed
    visib_fract: float | None = None  # px_count_visible / px_count_all
    # the share of the surface it shows alone that others hide (scenes.visibility), when computed
    invisib_surface: float | None = None


@dataclass(frozen=True)
class Frame:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32, z-depth in metres, 0 where no depth
    segmentation: np.ndarray  # (H, W) int32 object id per pixel, 0 for background
    intrinsics: CameraIntrinsics
    camera_to_world: np.ndarray  # 4x4, OpenCV camera axes
    objects: tuple[ObjectGroundTruth, ...]

    @property
    def K(self) -> np.ndarray:
        return self.intrinsics.K

    def object(self, name: str) -> ObjectGroundTruth:
        for o in self.objects:
            if o.name == name:
                return o
        raise KeyError(f"{name} is not in this frame; it holds {[o.name for o in self.objects]}")


def bbox_of(mask: np.ndarray) -> tuple[int, int, int, int]:
    """(x, y, width, height) of the mask's pixels; (-1, -1, -1, -1) for an empty mask."""
    # The rows and columns that hold a pixel, not every pixel's coordinates: a frame's masks
    # are mostly empty, and np.nonzero over each cost a tenth of the render.
    ys, xs = np.flatnonzero(mask.any(axis=1)), np.flatnonzero(mask.any(axis=0))
    if len(xs) == 0:
        return (-1, -1, -1, -1)
    return (int(xs[0]), int(ys[0]), int(xs[-1] - xs[0] + 1), int(ys[-1] - ys[0] + 1))
