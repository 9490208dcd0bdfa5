import numpy as np
import pytest

from scenes.camera import CameraIntrinsics
from scenes.depth_noise import DepthNoiseModel

INTR = CameraIntrinsics.realsense_d435()


def _plane(z: float) -> np.ndarray:
    return np.full((INTR.height, INTR.width), z, np.float32)


def test_axial_noise_grows_with_distance_and_matches_the_model():
    model = DepthNoiseModel(quantum=1e-6, grazing_deg=90.0)
    rng = np.random.default_rng(0)
    stds = []
    for z in (0.6, 1.0, 1.4):
        noisy = model.apply(_plane(z), INTR, rng)
        stds.append(noisy[noisy > 0].std())
        assert stds[-1] == pytest.approx(model.sigma(np.array(z)), rel=0.05)
    assert stds[0] < stds[1] < stds[2]


def test_quantised_to_millimetres():
    noisy = DepthNoiseModel().apply(_plane(0.8), INTR, np.random.default_rng(0))
    mm = noisy[noisy > 0] * 1000
    assert np.abs(mm - np.round(mm)).max() < 1e-3


def test_depth_edges_drop_out_and_missing_depth_stays_missing():
    depth = _plane(1.0)
    depth[:, 320:] = 0.7  # a step of 30 cm
    depth[:50] = 0.0
    noisy = DepthNoiseModel(edge_dropout=1.0).apply(depth, INTR, np.random.default_rng(0))
    assert np.all(noisy[100:, 319:321] == 0)
    assert np.all(noisy[:50] == 0)
    assert (noisy[100:, :300] > 0).all()


def test_grazing_surfaces_drop_out():
    v, u = np.indices((INTR.height, INTR.width))
    rays = np.stack([(u - INTR.cx) / INTR.fx, (v - INTR.cy) / INTR.fy, np.ones(u.shape)], -1)
    theta = np.radians(60)
    normal = np.array([0.0, np.sin(theta), np.cos(theta)])  # a plane tilted away from the camera
    along = rays @ normal
    depth = np.where(along > 0.05, 0.5 / np.maximum(along, 1e-9), 0).astype(np.float32)
    depth[depth > 5] = 0
    cos = np.abs(along) / np.linalg.norm(rays, axis=-1)
    angle = np.degrees(np.arccos(cos))
    model = DepthNoiseModel(edge_jump=10.0, grazing_deg=78.0)
    noisy = model.apply(depth, INTR, np.random.default_rng(0))
    interior = depth > 0
    interior[:2], interior[-2:], interior[:, :2], interior[:, -2:] = False, False, False, False
    grazing, facing = interior & (angle > 80), interior & (angle < 75)
    assert grazing.sum() > 1000 and facing.sum() > 1000
    assert (noisy[grazing] == 0).mean() > 0.95
    assert (noisy[facing] == 0).mean() < 0.02


def test_same_seed_same_noise():
    model = DepthNoiseModel()
    a = model.apply(_plane(0.9), INTR, np.random.default_rng(7))
    b = model.apply(_plane(0.9), INTR, np.random.default_rng(7))
    c = model.apply(_plane(0.9), INTR, np.random.default_rng(8))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
