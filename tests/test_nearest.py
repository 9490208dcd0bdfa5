"""The nearest-point look-up table: each query matches the point its cell holds, cells found by
the floor of the query's grid coordinates and clamped to the grid."""

import numpy as np
from scipy.spatial import cKDTree

from perception.geometry.nearest import NearestGrid


def _reference(grid: NearestGrid, q: np.ndarray) -> np.ndarray:
    cell = np.floor((q - grid.origin) / grid.voxel).astype(np.int64)
    cell = np.clip(cell, 0, grid.shape - 1)
    return grid.table[cell[:, 0], cell[:, 1], cell[:, 2]]


def test_queries_inside_beside_and_far_outside_the_grid_match_their_cells_point():
    rng = np.random.default_rng(0)
    points = rng.normal(0, 0.03, (800, 3))
    grid = NearestGrid(points, voxel=0.004)
    inside = rng.uniform(points.min(0), points.max(0), (3000, 3))
    # Just below the grid's origin (truncation and the floor part ways there) and far off it.
    below = grid.origin + rng.uniform(-0.99 * grid.voxel, 0, (500, 3))
    far = rng.normal(0, 1.0, (500, 3))
    q = np.concatenate([inside, below, far])
    dist, idx = grid.query(q)
    assert np.array_equal(idx, _reference(grid, q))
    assert np.allclose(dist, np.linalg.norm(q - points[idx], axis=1), rtol=0, atol=1e-15)
    # Inside the grid the match is within a cell's diagonal of the true nearest point.
    true, _ = cKDTree(points).query(inside)
    assert np.all(dist[: len(inside)] <= true + np.sqrt(3) * grid.voxel)
