"""Which object to take next from clutter, decided from what the camera sees: the detections'
points and the estimated poses, never the simulator's state.

A person clearing a heap takes first what nothing rests on, then what is surely seen, then
what lies highest: lifting an object from under another drags it along, and an ambiguous pose
is more likely to miss. What another lies on wholly (a box in a bowl) is not taken at all
until that one is gone (`Candidate.carries`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class PickOrderConfig:
    footprint: float = 0.01  # metres: another object's point this near in x-y lies over it
    clearance: float = 0.01  # metres: ... and this far above its surface there
    burden_points: int = 30  # observed points of others over it that make it burdened
    on_table: float = 0.02  # metres: a detection whose points lie this far below the top is off
    # An object with another lying on it, most of the other's seen points over it (a box in a
    # bowl), is no target: lifted from under, it carries the other along (a failure of the
    # pick). Left on the table, it waits for a hand to take what lies on it.
    carry_fraction: float = 0.5


@dataclass(frozen=True)
class Candidate:
    """One detected object as the camera sees it."""

    name: str
    top: float  # the highest of its observed points, world z
    burdened: bool  # another object's observed points lie on it
    confident: bool | None  # verified sources: the pose's confidence; None without verification
    carries: bool = False  # another object lies on it, most of that one's points over it

    def key(self) -> tuple:
        return (self.burdened, self.confident is False, -self.top)


def on_the_table(
    points: np.ndarray,
    table_top: float,
    table_x: tuple[float, float],
    table_y: tuple[float, float],
    config: PickOrderConfig = PickOrderConfig(),
) -> bool:
    """Whether a detection's observed world points lie on the table (their median over its
    top, inside its edges): a fallen object seen on the floor is no target."""
    if len(points) == 0:
        return False
    x, y, z = np.median(points, axis=0)
    inside = table_x[0] < x < table_x[1] and table_y[0] < y < table_y[1]
    return bool(inside and z > table_top - config.on_table)


def points_over(
    model_points: np.ndarray, others: np.ndarray, config: PickOrderConfig = PickOrderConfig()
) -> int:
    """How many of `others` (world points) lie over the surface `model_points`: within
    `footprint` of one of its points in x-y and more than `clearance` above the highest of
    those.

        over = #{p in others : N(p) != {} and p_z > max_{q in N(p)} q_z + clearance},
        N(p) = {q in model_points : |p_xy - q_xy| <= footprint}
    """
    return int(np.count_nonzero(_over(model_points, others, config)))


def _over(model_points: np.ndarray, others: np.ndarray, config: PickOrderConfig) -> np.ndarray:
    """(len(others),) whether each of `others` lies over the surface (`points_over`)."""
    out = np.zeros(len(others), bool)
    if len(others) == 0 or len(model_points) == 0:
        return out
    # Only points above the surface's lowest and over its footprint's box can count: in a
    # heap that leaves a few hundred of tens of thousands.
    lo = model_points[:, :2].min(axis=0) - config.footprint
    hi = model_points[:, :2].max(axis=0) + config.footprint
    keep = (
        (others[:, 2] > model_points[:, 2].min() + config.clearance)
        & np.all(others[:, :2] >= lo, axis=1)
        & np.all(others[:, :2] <= hi, axis=1)
    )
    cand = others[keep]
    if len(cand) == 0:
        return out
    pairs = cKDTree(cand[:, :2]).sparse_distance_matrix(
        cKDTree(model_points[:, :2]), config.footprint, output_type="ndarray"
    )
    if len(pairs) == 0:
        return out
    highest = np.full(len(cand), -np.inf)
    np.maximum.at(highest, pairs["i"], model_points[pairs["j"], 2])
    # -inf where no surface point is near: such a point lies beside the object, not over it
    out[keep] = np.isfinite(highest) & (cand[:, 2] > highest + config.clearance)
    return out


def burdened(
    model_points: np.ndarray, others: np.ndarray, config: PickOrderConfig = PickOrderConfig()
) -> bool:
    """Whether `others` (world points seen of the other objects) lie on an object whose
    surface at its estimated pose is `model_points`: at least `burden_points` of them over it
    (`points_over`)."""
    return points_over(model_points, others, config) >= config.burden_points


def rank(
    observed: dict[str, np.ndarray],
    surfaces: dict[str, np.ndarray],
    confident: dict[str, bool],
    config: PickOrderConfig = PickOrderConfig(),
) -> list[Candidate]:
    """The objects with an estimated surface (`surfaces`: model points at the estimated pose,
    world), best first: nothing on it, then confident, then the highest. `observed` holds
    every detection's world points, those of objects without a pose included. A candidate
    `carries` another where at least `burden_points` of that one's points, and at least
    `carry_fraction` of them, lie over it."""
    out = []
    for name, surface in surfaces.items():
        seen = observed.get(name, surface)
        others = [p for k, p in observed.items() if k != name]
        rest = np.vstack(others) if others else np.zeros((0, 3))
        # one pass over all the others' points, then each one's count of them over it
        sizes = np.array([len(p) for p in others], int)
        owner = np.repeat(np.arange(len(others)), sizes)
        over = np.bincount(owner[_over(surface, rest, config)], minlength=len(others))
        out.append(
            Candidate(
                name=name,
                top=float(seen[:, 2].max()),
                burdened=bool(over.sum() >= config.burden_points),
                confident=confident.get(name),
                carries=bool(
                    np.any((over >= config.burden_points) & (over >= config.carry_fraction * sizes))
                ),
            )
        )
    return sorted(out, key=Candidate.key)
