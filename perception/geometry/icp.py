"""Point-to-plane ICP against an object model: the classical baseline, from a coarse start or
from the network's pose.

Each iteration matches the observed points (moved into the model frame by the
current estimate) to their nearest model points (scipy KD-tree) and solves the
linearised point-to-plane problem min sum(((I + [w]x) s + v - m) . n)^2.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import product

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from perception.geometry.nearest import NearestGrid


@dataclass(frozen=True)
class IcpResult:
    R: np.ndarray  # model to camera
    t: np.ndarray
    fitness: float  # share of observed points within `inlier` of the model
    rmse: float  # of the inliers, metres


class PointToPlaneIcp:
    def __init__(
        self,
        model_points: np.ndarray,
        model_normals: np.ndarray,
        iterations: int = 30,
        max_distance: float = 0.02,
        inlier: float = 0.005,
        grid: float | NearestGrid | None = None,
    ):
        """`grid`: match by `NearestGrid` look-up with cells of this size (metres), or by that
        look-up table itself, instead of the exact KD-tree: several times faster, approximate
        within half a cell's diagonal."""
        self.points, self.normals = model_points, model_normals
        if isinstance(grid, NearestGrid):
            self.tree = grid
        else:
            self.tree = NearestGrid(model_points, grid) if grid else cKDTree(model_points)
        self.iterations, self.max_distance, self.inlier = iterations, max_distance, inlier

    def refine(
        self, observed: np.ndarray, R: np.ndarray, t: np.ndarray, iterations: int | None = None
    ) -> IcpResult:
        """Align `observed` (N, 3) camera-frame points starting from model-to-camera (R, t),
        for `iterations` (default: the solver's) iterations at most."""
        R, t = np.array(R, dtype=np.float64), np.array(t, dtype=np.float64)
        max_d = self.max_distance
        for _ in range(self.iterations if iterations is None else iterations):
            src = (observed - t) @ R
            d, idx = self.tree.query(src)
            keep = d < max_d
            if keep.sum() < 6:
                break
            s, m, n = src[keep], self.points[idx[keep]], self.normals[idx[keep]]
            A = np.hstack([_cross(s, n), n])
            b = np.einsum("ij,ij->i", m - s, n)
            # The 6x6 normal equations (with a whisker of damping for flat or thin clouds)
            # cost a tenth of a least-squares solve of the tall system.
            x = np.linalg.solve(A.T @ A + 1e-12 * np.eye(6), A.T @ b)
            dR = _rodrigues(x[:3])
            # src' = dR src + dv  <=>  R' = R dR^T, t' = t - R' dv
            R = R @ dR.T
            t = t - R @ x[3:]
            max_d = max(self.inlier * 2, max_d * 0.8)
            if np.linalg.norm(x) < 1e-6:
                break
        d, _ = self.tree.query((observed - t) @ R)
        inl = d < self.inlier
        rmse = float(np.sqrt((d[inl] ** 2).mean())) if inl.any() else float("inf")
        return IcpResult(R, t, float(inl.mean()), rmse)

    def refine_many(
        self, observed: np.ndarray, R: np.ndarray, t: np.ndarray, iterations: int
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """`refine` of B starts at once, (B, 3, 3) and (B, 3), vectorised over the starts:
        the refined (R, t) and each one's fitness. For the many short runs of a coarse search,
        where calling `refine` per start would cost mostly Python."""
        R, t = np.array(R, dtype=np.float64), np.array(t, dtype=np.float64)
        B, N = len(R), len(observed)
        max_d = self.max_distance
        for _ in range(iterations):
            src = ((observed[None] - t[:, None]) @ R).reshape(-1, 3)
            d, idx = self.tree.query(src)
            m = np.take(self.points, idx, axis=0)
            n = np.take(self.normals, idx, axis=0)
            # The rows [s x n, n] of the linearised system, zero where the match is too far
            # (weights 0 or 1: the normal equations of the kept rows).
            A = np.empty((B * N, 6))
            A[:, :3] = _cross(src, n)
            A[:, 3:] = n
            A *= (d < max_d)[:, None]
            b = np.einsum("ij,ij->i", m - src, n).reshape(B, N, 1)
            A = A.reshape(B, N, 6)
            At = A.transpose(0, 2, 1)
            normal = At @ A
            normal += 1e-9 * np.eye(6)
            x = np.linalg.solve(normal, At @ b)[..., 0]
            dR = Rotation.from_rotvec(x[:, :3]).as_matrix()
            R = R @ np.transpose(dR, (0, 2, 1))
            t = t - (R @ x[:, 3:, None])[..., 0]
            max_d = max(self.inlier * 2, max_d * 0.8)
        d, _ = self.tree.query(((observed[None] - t[:, None]) @ R).reshape(-1, 3))
        return R, t, (d.reshape(B, N) < self.inlier).mean(axis=1)

    def from_coarse(
        self,
        observed: np.ndarray,
        screen_points: int = 150,
        screen_iterations: int = 8,
        keep: int = 3,
    ) -> IcpResult:
        """No prior pose: start at the cloud's centroid, pushed back by the model's radius along
        the viewing ray, in each of the 24 rotations of the cube. Every start runs a few
        iterations on a subsample of the cloud; the `keep` best fits are then refined on all of
        it and the best is returned (a fifth of the cost of refining all 24 fully)."""
        centre = observed.mean(axis=0)
        radius = np.linalg.norm(self.points - self.points.mean(0), axis=1).mean()
        t0 = centre + centre / np.linalg.norm(centre) * radius * 0.5
        step = max(1, len(observed) // screen_points)
        sub = observed[::step]
        starts = [self.refine(sub, R0, t0, screen_iterations) for R0 in cube_rotations()]
        starts.sort(key=lambda r: (r.fitness, -r.rmse), reverse=True)
        best = None
        for s in starts[:keep]:
            res = self.refine(observed, s.R, s.t)
            if best is None or (res.fitness, -res.rmse) > (best.fitness, -best.rmse):
                best = res
        return best


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise a x b of (N, 3) arrays (np.cross costs several times more on short arrays)."""
    return np.stack(
        [
            a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1],
            a[:, 2] * b[:, 0] - a[:, 0] * b[:, 2],
            a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0],
        ],
        axis=1,
    )


def _rodrigues(w: np.ndarray) -> np.ndarray:
    """The rotation matrix of rotation vector w: I + sin(a) K + (1 - cos(a)) K^2, a = |w|."""
    a = float(np.linalg.norm(w))
    if a < 1e-12:
        return np.eye(3)
    k = w / a
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(a) * K + (1 - np.cos(a)) * (K @ K)


def cube_rotations() -> list[np.ndarray]:
    """The 24 proper rotations that map the axes onto the axes (a new list of copies: callers
    may extend it)."""
    return [M.copy() for M in _CUBE_ROTATIONS]


def _cube_rotations() -> tuple[np.ndarray, ...]:
    out = []
    for perm in ((0, 1, 2), (1, 2, 0), (2, 0, 1), (0, 2, 1), (2, 1, 0), (1, 0, 2)):
        for signs in product((1, -1), repeat=3):
            M = np.zeros((3, 3))
            for row, (col, sgn) in enumerate(zip(perm, signs, strict=True)):
                M[row, col] = sgn
            if np.isclose(np.linalg.det(M), 1.0):
                out.append(M)
    return tuple(out)


_CUBE_ROTATIONS = _cube_rotations()
