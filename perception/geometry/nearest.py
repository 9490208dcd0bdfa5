"""Nearest model point by table look-up: each cell of a voxel grid around the model holds the
index of the model point nearest its centre (computed once with a KD-tree). A query costs a
few array operations instead of a tree search, at the price of an approximate match (within
about a cell's half-diagonal of the true nearest point): what the many short ICP runs of
verification need; final alignments use the exact tree.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


class NearestGrid:
    def __init__(
        self,
        points: np.ndarray,
        voxel: float = 0.003,
        margin: float = 0.03,
        table: np.ndarray | None = None,
    ):
        """`table`: the look-up table of these points, voxel and margin, built before (kept on
        disk by the caller); without it the table is built here."""
        self.points = np.asarray(points, dtype=np.float64)
        self.voxel = voxel
        self.origin = self.points.min(axis=0) - margin
        self.shape = np.ceil((self.points.max(axis=0) + margin - self.origin) / voxel).astype(int)
        if table is None:
            axes = [self.origin[k] + (np.arange(self.shape[k]) + 0.5) * voxel for k in range(3)]
            centres = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
            # on every core: each centre's nearest point is its own, whatever the split
            _, idx = cKDTree(self.points).query(centres, workers=-1)
            table = idx.astype(np.int32).reshape(self.shape)
        elif table.shape != tuple(self.shape):
            raise ValueError(f"a {table.shape} table for a {tuple(self.shape)} grid")
        self.table = table
        self._flat = self.table.ravel()
        self._strides = (self.shape[1] * self.shape[2], self.shape[2], 1)
        self._columns = np.ascontiguousarray(self.points.T)

    def query(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(distance to the matched point, its index) for each (N, 3) query point; points
        outside the grid match the point of the nearest border cell."""
        # A coordinate at a time: arithmetic between (N, 3) and (3,) arrays runs numpy's inner
        # loop three elements long, several times slower than on whole columns.
        flat = np.zeros(len(q), np.int64)
        for k in range(3):
            # Truncation is the floor here: what it rounds up (-1 < x < 0) is clipped to 0.
            cell = ((q[:, k] - self.origin[k]) / self.voxel).astype(np.int64)
            np.maximum(cell, 0, out=cell)  # np.clip costs twice these two on short arrays
            np.minimum(cell, self.shape[k] - 1, out=cell)
            cell *= self._strides[k]
            flat += cell
        idx = self._flat[flat]
        squared = np.zeros(len(q))
        for k in range(3):
            diff = q[:, k] - self._columns[k].take(idx)
            diff *= diff
            squared += diff
        return np.sqrt(squared), idx
