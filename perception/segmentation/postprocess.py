"""From a class map to instance masks the pose estimator can use: one connected region per class
(YCB-Video has at most one instance of each object), small regions removed, a confidence each.
Objects found with too few pixels are reported as not found, never guessed."""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class Detection:
    obj_id: int
    mask: np.ndarray  # (H, W) bool
    confidence: float  # mean class probability over the mask
    pixels: int


@dataclass
class Detections:
    found: dict[int, Detection] = field(default_factory=dict)
    too_small: dict[int, int] = field(default_factory=dict)  # obj_id -> pixels it had


def instances(
    probabilities: np.ndarray,
    class_ids: list[int],
    min_pixels: int = 150,
    min_confidence: float = 0.5,
) -> Detections:
    """probabilities (C, H, W), softmax over classes with class 0 the background."""
    return instances_from_labels(
        probabilities.argmax(axis=0),
        probabilities.max(axis=0),
        class_ids,
        min_pixels,
        min_confidence,
    )


def instances_from_labels(
    labels: np.ndarray,
    confidence: np.ndarray,
    class_ids: list[int],
    min_pixels: int = 150,
    min_confidence: float = 0.5,
) -> Detections:
    """The same from the class map (H, W) and each pixel's probability of its class (H, W): what
    a caller that computed the argmax on its own device passes, instead of all C maps."""
    out = Detections()
    # Each class's bounding box in one pass; its components are then found inside the box
    # only, not over the whole image once per class.
    boxes = ndimage.find_objects(labels)
    if len(boxes) > len(class_ids):
        raise ValueError(
            f"the class map holds class {len(boxes)} but only {len(class_ids)} object classes "
            "were given: pass the network's class ids"
        )
    for c, box in enumerate(boxes, start=1):
        if box is None:
            continue
        n, comp, stats, _ = cv2.connectedComponentsWithStats((labels[box] == c).astype(np.uint8), 8)
        if n <= 1:
            continue
        biggest = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
        area = int(stats[biggest, cv2.CC_STAT_AREA])
        obj_id = class_ids[c - 1]
        if area < min_pixels:
            out.too_small[obj_id] = area
            continue
        inside = comp == biggest
        conf = float(confidence[box][inside].mean())
        if conf < min_confidence:
            out.too_small[obj_id] = area
            continue
        mask = np.zeros(labels.shape, bool)
        mask[box] = inside
        out.found[obj_id] = Detection(obj_id, mask, conf, area)
    return out
