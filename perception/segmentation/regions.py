"""Object regions without class: the segmentation network's foreground cut into one region per
object at the depth image's discontinuities.

What a network trained on one set of textures gets right on textures it never saw is where the
objects are, not which they are (docs/segmentation.md, "Appearances it never saw"): the regions
here carry no class, and `identification` names them against the scene's models.

A pixel lies on a depth edge when its depth differs from a 4-neighbour's by more than `edge`
times its own depth (a relative step: a pixel at 1 m covers 1.6 mm across, so a fixed step
would cut steep surfaces far away and miss small steps near). The foreground less its edges
falls into connected components; the edge pixels are then given to their nearest component and
components smaller than `min_pixels` to the neighbour they share most border with.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage


@dataclass(frozen=True)
class RegionConfig:
    # Chosen on validation frames of photographic and proxy textures (docs/segmentation.md):
    # 0.005 cuts curved objects into pieces, 0.02 leaves touching objects joined.
    edge: float = 0.01  # relative depth step between neighbouring pixels that separates objects
    min_pixels: int = 300  # smaller pieces are merged into a neighbour (or dropped when alone)
    drop_pixels: int = 60  # an isolated piece smaller than this is noise, not an object


def depth_edges(depth: np.ndarray, edge: float) -> np.ndarray:
    """(H, W) bool: pixels whose depth steps by more than `edge` x depth to a 4-neighbour, or
    that have no depth."""
    d = np.where(np.isfinite(depth), depth, 0.0).astype(np.float32)
    scale = edge * np.maximum(d, 0.3)  # missing depth (0) would make every step an edge
    out = d <= 0
    dx = np.abs(d[:, 1:] - d[:, :-1]) > np.minimum(scale[:, 1:], scale[:, :-1])
    dy = np.abs(d[1:] - d[:-1]) > np.minimum(scale[1:], scale[:-1])
    out[:, 1:] |= dx
    out[:, :-1] |= dx
    out[1:] |= dy
    out[:-1] |= dy
    return out


def _grow(labels: np.ndarray, foreground: np.ndarray) -> np.ndarray:
    """Every foreground pixel without a label takes its nearest labelled pixel's."""
    if not (labels > 0).any():
        return labels
    _, (iy, ix) = ndimage.distance_transform_edt(labels == 0, return_indices=True)
    grown = labels[iy, ix]
    grown[~foreground] = 0
    return grown


def _merge_small(labels: np.ndarray, cfg: RegionConfig) -> np.ndarray:
    """Pieces under `min_pixels` joined to the neighbour with the longest shared border; alone
    and under `drop_pixels`, dropped."""
    kernel = np.ones((3, 3), np.uint8)
    for _ in range(3):  # a piece can border only other small pieces the first time round
        ids, counts = np.unique(labels[labels > 0], return_counts=True)
        small = ids[counts < cfg.min_pixels]
        if len(small) == 0:
            break
        for s in small[np.argsort(counts[counts < cfg.min_pixels])]:
            piece = labels == s
            if not piece.any():
                continue
            ring = cv2.dilate(piece.astype(np.uint8), kernel).astype(bool) & ~piece
            near = labels[ring]
            near = near[(near > 0) & (near != s)]
            if len(near):
                labels[piece] = np.bincount(near).argmax()
            elif piece.sum() < cfg.drop_pixels:
                labels[piece] = 0
    return labels


def object_regions(
    foreground: np.ndarray, depth: np.ndarray, cfg: RegionConfig = RegionConfig()
) -> list[np.ndarray]:
    """(H, W) bool masks, one per object region, largest first."""
    foreground = np.asarray(foreground, dtype=bool)
    if depth.shape != foreground.shape:
        raise ValueError(f"depth {depth.shape} and foreground {foreground.shape} differ in size")
    core = foreground & ~depth_edges(depth, cfg.edge)
    _, labels = cv2.connectedComponents(core.astype(np.uint8), connectivity=4)
    labels = _merge_small(_grow(labels.astype(np.int32), foreground), cfg)
    ids, counts = np.unique(labels[labels > 0], return_counts=True)
    return [labels == i for i in ids[np.argsort(-counts, kind="stable")]]
