"""The invisible surface percentage: the paper's depth test on synthetic depth, and on rendered
frames against the renderer's own masks."""

import numpy as np
import pytest

from scenes import build_scene
from scenes.camera import CameraIntrinsics
from scenes.visibility import invisible_surface, seen_points

K = CameraIntrinsics(width=64, height=48, fx=50.0, fy=50.0, cx=32.0, cy=24.0)


def _plate(z: float = 1.0) -> np.ndarray:
    """Points of a plate facing the camera at depth z, inside the view."""
    u, v = np.meshgrid(np.linspace(10, 54, 12), np.linspace(8, 40, 9))
    x, y = (u - K.cx) / K.fx * z, (v - K.cy) / K.fy * z
    return np.stack([x.ravel(), y.ravel(), np.full(u.size, z)], axis=1)


def test_a_point_is_seen_where_the_depth_is_within_two_centimetres():
    pts = _plate()
    assert seen_points(pts, np.full((48, 64), 1.015, np.float32), K).all()
    assert not seen_points(pts, np.full((48, 64), 0.97, np.float32), K).any()  # 3 cm in front
    assert not seen_points(pts, np.zeros((48, 64), np.float32), K).any()  # no depth
    behind = pts * np.array([1, 1, -1])
    assert not seen_points(behind, np.full((48, 64), 1.0, np.float32), K).any()


def test_an_occluder_over_half_the_plate_hides_half_its_surface():
    pts, alone = _plate(), np.full((48, 64), 1.0, np.float32)
    scene = alone.copy()
    scene[:, :32] = 0.6  # something nearer covers the left half
    hidden = invisible_surface(pts, np.eye(4), scene, alone, K)
    expected = np.mean(K.project(pts)[:, 0] < 31.5)
    assert hidden == pytest.approx(expected, abs=1e-9)
    assert 0.4 < hidden < 0.6
    assert invisible_surface(pts, np.eye(4), alone, alone, K) == 0.0
    # nothing of it in view, even alone: all hidden
    assert invisible_surface(pts + [5.0, 0, 0], np.eye(4), alone, alone, K) == 1.0


@pytest.fixture(scope="module")
def pile_frame():
    with build_scene("ycb_table", seed=3, placement="pile") as s:
        return s.render(amodal=True), {o.name: o.model.points for o in s.objects}


def test_visible_fractions_agree_with_the_renderers_masks(pile_frame):
    pile_frame = pile_frame[0]
    for o in pile_frame.objects:
        assert o.px_count_visible == int((pile_frame.segmentation == o.obj_id).sum())
        assert o.px_count_all >= o.px_count_visible
        assert o.visib_fract == pytest.approx(o.px_count_visible / o.px_count_all)
    fractions = [o.visib_fract for o in pile_frame.objects]
    assert min(fractions) < 0.6 < max(fractions)  # a heap: some hidden, some in full view


def test_the_seen_surface_lies_on_the_objects_own_mask(pile_frame):
    """Points the depth test calls seen project onto the object's visible mask; the hidden
    share rises as the visible fraction falls."""
    f, points = pile_frame
    hidden, occluded = [], []
    for o in f.objects:
        m2c = o.model_to_camera
        pts = points[o.name] @ m2c[:3, :3].T + m2c[:3, 3]
        seen = seen_points(pts, f.depth, f.intrinsics)
        if seen.sum() < 20:
            continue
        uv = np.round(f.intrinsics.project(pts[seen])).astype(int)
        on_mask = f.segmentation[uv[:, 1], uv[:, 0]] == o.obj_id
        assert on_mask.mean() > 0.9, o.name
        hidden.append(o.invisib_surface)
        occluded.append(1 - o.visib_fract)
    assert np.corrcoef(hidden, occluded)[0, 1] > 0.8
