"""Where a scene's objects start before physics settles them: scattered apart (`drop`), standing
apart (`upright`), heaped in a box that is then lifted away (`pile`), or standing at touching
distance (`packed`), as VGN and GIGA set up their clutter-removal scenes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from scenes.objects.object_set import ObjectSet

LIFT = 0.005  # every placement's lowest point starts this far above the table


@dataclass(frozen=True)
class Placement:
    name: str
    pos: np.ndarray
    quat: np.ndarray  # w, x, y, z


@dataclass(frozen=True)
class Region:
    """An axis-aligned rectangle of the table top, world metres."""

    x: tuple[float, float]
    y: tuple[float, float]

    @property
    def centre(self) -> np.ndarray:
        return np.array([np.mean(self.x), np.mean(self.y)])

    @property
    def half(self) -> np.ndarray:
        return np.array([np.ptp(self.x) / 2, np.ptp(self.y) / 2])


@dataclass(frozen=True)
class PileBox:
    """The open box a pile is dropped into: its inner half-width and wall height, metres.
    Its centre is drawn within `centre_jitter` of the workspace's."""

    half_width: float = 0.15
    wall_height: float = 0.30
    wall_thickness: float = 0.01
    centre_jitter: float = 0.05
    lift_speed: float = 0.25  # m/s: the box is lifted away this fast once the heap is still
    drop_height: float = 0.03  # each object's lowest point starts this far above the heap
    drop_interval: float = 0.35  # simulated seconds between drops


def orientation(rng: np.random.Generator, placement: str) -> Rotation:
    """Upright (the model frame's z up, as the YCB-Video models stand) with a random yaw for
    `upright` and `packed`; uniformly random otherwise."""
    if placement in ("upright", "packed"):
        return Rotation.from_euler("z", rng.uniform(0.0, 2 * np.pi))
    return Rotation.random(random_state=rng)


def _placement(name: str, rot: Rotation, xy: np.ndarray, z: float) -> Placement:
    q = rot.as_quat()  # x, y, z, w
    return Placement(name, np.array([xy[0], xy[1], z]), np.array([q[3], *q[:3]]))


def scattered(
    object_set: ObjectSet,
    chosen: list[str],
    rng: np.random.Generator,
    region: Region,
    table_top: float,
    placement: str = "drop",
    rotate: Callable[[str, np.random.Generator], Rotation] | None = None,
) -> list[Placement] | None:
    """`drop` and `upright`: orientations (or `rotate(name, rng)`) over footprints that do not
    overlap, anywhere in `region`; None where 200 draws find no room for one of them."""
    cx, cy = region.centre
    hx, hy = region.half
    boxes: list[tuple[np.ndarray, np.ndarray]] = []
    placements = []
    for name in chosen:
        hull = np.vstack(object_set.get(name).collision)
        for _ in range(200):
            rot = rotate(name, rng) if rotate else orientation(rng, placement)
            pts = rot.apply(hull)
            xy = np.array([rng.uniform(cx - hx, cx + hx), rng.uniform(cy - hy, cy + hy)])
            z = table_top + LIFT - pts[:, 2].min()
            world = pts + np.array([*xy, z])
            bmin, bmax = world.min(axis=0), world.max(axis=0)
            if all(np.any(bmax[:2] < b0[:2]) or np.any(bmin[:2] > b1[:2]) for b0, b1 in boxes):
                boxes.append((bmin, bmax))
                placements.append(_placement(name, rot, xy, z))
                break
        else:
            return None
    return placements


@dataclass(frozen=True)
class PileDrop:
    """One object's drop into the pile's box: its orientation, the spots (model origin, world
    x-y) it may fall from, and its origin's height above its own lowest point. The drop
    (`scenes.ycb_table`) takes the spot where the heap is lowest at that moment."""

    name: str
    quat: np.ndarray  # w, x, y, z
    spots: np.ndarray  # (S, 2)
    origin_height: float
    footprint: np.ndarray  # (2,) half-extent in x-y of the rotated object
    centre: np.ndarray  # (2,) from the model origin to the rotated footprint's centre, x-y


def heaped(
    object_set: ObjectSet,
    chosen: list[str],
    rng: np.random.Generator,
    centre: np.ndarray,
    box: PileBox,
    spots: int = 6,
) -> list[PileDrop]:
    """`pile`: a random orientation and a few spots in the box at `centre` for each object, in
    the order they are dropped."""
    drops = []
    for name in chosen:
        hull = np.vstack(object_set.get(name).collision)
        rot = orientation(rng, "pile")
        pts = rot.apply(hull)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        # The footprint's centre may wander as far as the box lets it (not at all where the
        # object is wider than the box: the walls then hold it as it falls).
        room = np.maximum(box.half_width - (hi[:2] - lo[:2]) / 2, 0.0)
        xy = centre + rng.uniform(-room, room, (spots, 2)) - (hi[:2] + lo[:2]) / 2
        q = rot.as_quat()
        quat = np.array([q[3], *q[:3]])
        drops.append(
            PileDrop(name, quat, xy, float(-lo[2]), (hi[:2] - lo[:2]) / 2, (hi[:2] + lo[:2]) / 2)
        )
    return drops


def _first_touch(
    tree: cKDTree,
    foot: np.ndarray,
    direction: np.ndarray,
    radius: float,
    step: float,
    gap: float,
    batch: int = 32,
) -> float:
    """The first of radius, radius - step, ... (while above 0) at which `foot` moved that far
    along `direction` comes within `gap` of the tree's points; the first radius at or below 0
    if none does. The slide's positions are queried `batch` at a time, not one by one."""
    radii = []
    while radius > 0:
        radii.append(radius)
        radius -= step
    for k in range(0, len(radii), batch):
        chunk = np.array(radii[k : k + batch])
        moved = foot[None] + chunk[:, None, None] * direction
        d, _ = tree.query(moved.reshape(-1, 2), distance_upper_bound=gap)
        close = (d.reshape(len(chunk), -1) < gap).any(axis=1)
        if close.any():
            return float(chunk[int(np.argmax(close))])
    return radius


def packed(
    object_set: ObjectSet,
    chosen: list[str],
    rng: np.random.Generator,
    centre: np.ndarray,
    table_top: float,
    gap: float = 0.006,
    step: float = 0.002,
) -> list[Placement]:
    """`packed`: each object upright with a random yaw, slid towards the group from a random
    direction until its footprint (its surface points seen from above) comes within `gap` of
    another's: standing at touching distance, as in VGN's packed scenes."""
    placed: list[np.ndarray] = []  # footprints, world x-y
    placements = []
    for name in chosen:
        model = object_set.get(name)
        rot = orientation(rng, "packed")
        pts = rot.apply(np.array(model.points))
        # every fourth surface point: still under a centimetre apart on the largest object
        foot = pts[::4, :2] - (pts[:, :2].max(axis=0) + pts[:, :2].min(axis=0)) / 2
        z = table_top + LIFT - pts[:, 2].min()
        if not placed:
            xy = centre.copy()
        else:
            tree = cKDTree(np.vstack(placed))
            group = np.vstack(placed).mean(axis=0)
            heading = rng.uniform(0.0, 2 * np.pi)
            direction = np.array([np.cos(heading), np.sin(heading)])
            # From just outside the group, so the slide is a few centimetres, not the table.
            reach = np.linalg.norm(np.vstack(placed) - group, axis=1).max()
            radius = reach + np.linalg.norm(foot, axis=1).max() + gap
            radius = _first_touch(tree, foot + group, direction, radius, step, gap)
            xy = group + (radius + step) * direction
        offset = xy - (pts[:, :2].max(axis=0) + pts[:, :2].min(axis=0)) / 2
        placed.append(foot + xy)
        placements.append(_placement(name, rot, offset, z))
    return placements
