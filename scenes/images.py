"""Turn depth and segmentation images into pictures a person can look at."""

from __future__ import annotations

import cv2
import numpy as np


def colourize_depth(
    depth: np.ndarray, near: float | None = None, far: float | None = None
) -> np.ndarray:
    """(H, W) metres -> (H, W, 3) uint8 RGB, turbo colour map; pixels without depth are black."""
    valid = depth > 0
    if not valid.any():
        return np.zeros((*depth.shape, 3), np.uint8)
    near = float(np.percentile(depth[valid], 1)) if near is None else near
    far = float(np.percentile(depth[valid], 99)) if far is None else far
    scaled = np.clip((depth - near) / max(far - near, 1e-6), 0, 1)
    bgr = cv2.applyColorMap((255 * (1 - scaled)).astype(np.uint8), cv2.COLORMAP_TURBO)
    bgr[~valid] = 0
    return bgr[..., ::-1].copy()


def instance_colours(n: int = 256) -> np.ndarray:
    """A fixed, well-separated colour per instance id; id 0 (background) is black."""
    hues = (np.arange(n) * 0.618033988749895) % 1.0
    hsv = np.stack([hues * 180, np.full(n, 200), np.full(n, 230)], axis=1).astype(np.uint8)
    rgb = cv2.cvtColor(hsv[None], cv2.COLOR_HSV2RGB)[0]
    rgb[0] = 0
    return rgb


def colourize_segmentation(seg: np.ndarray) -> np.ndarray:
    return instance_colours(max(256, int(seg.max()) + 1))[seg]
