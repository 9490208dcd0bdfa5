import numpy as np
import pytest

from grasp_demo.planning.grasps import (
    GraspConfig,
    cached_grasps,
    cells,
    closing_width,
    compute_grasps,
    hand_collides,
    spread,
)
from scenes.objects.procedural import build_object

CFG = GraspConfig(surface_samples=500, max_pairs=150)


def test_box_grasps_are_antipodal_and_fit_the_hand():
    model = build_object("004_sugar_box")  # 38 x 89 x 175 mm
    grasps = compute_grasps(model, CFG)
    assert grasps.feasible and np.all(grasps.widths < 0.08)
    best = grasps.poses[0]
    R = best[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3), atol=1e-9)
    # The only width under 8 cm is the 38 mm one: the closing axis is the box's x axis.
    assert abs(abs(R[:, 1] @ [1, 0, 0]) - 1) < 0.1
    assert abs(grasps.widths[0] - 0.038) < 0.004


def test_a_bottle_keeps_grasps_on_its_cap():
    # Pairs across the body outnumber those across the cap a hundred to one: drawn by quality
    # alone, none of the pairs kept would lie on the cap.
    model = build_object("006_mustard_bottle")
    grasps = compute_grasps(model, CFG)
    top = model.points[:, 2].max()
    on_cap = grasps.poses[:, 2, 3] > top - 0.025
    assert on_cap.sum() >= 20
    assert np.all(grasps.widths[on_cap] < 0.035)  # across the 28 mm cap


def test_spread_takes_the_best_of_every_cell_first():
    points = np.array([[0, 0, 0], [0.001, 0, 0], [0.5, 0, 0], [0.002, 0, 0], [0.6, 0, 0]])
    value = np.array([5.0, 4, 3, 9, 1])
    assert spread(cells(points, 0.02), value, 5).tolist() == [3, 2, 4, 0, 1]
    assert spread(cells(points, 0.02), value, 2).tolist() == [3, 2]


def test_objects_wider_than_the_hand_have_no_grasp():
    assert not compute_grasps(build_object("002_master_chef_can"), CFG).feasible  # 102 mm
    assert not compute_grasps(build_object("036_wood_block"), CFG).feasible  # 85 mm square


def test_the_open_hand_collides_with_points_under_its_fingers_only():
    between = np.array([[[0.0, 0.0, 0.0]]])
    under_finger = np.array([[[0.0, 0.05, -0.02]]])
    behind_palm = np.array([[[0.0, 0.0, -0.09]]])
    assert not hand_collides(between, 0.1)[0]
    assert hand_collides(under_finger, 0.1)[0]
    assert hand_collides(behind_palm, 0.1)[0]


def test_a_margin_keeps_points_beside_the_hand_off_it():
    beside_finger = np.array([[[0.0, 0.065, -0.02]]])  # 5 mm outside the open finger
    assert not hand_collides(beside_finger, 0.1)[0]
    assert hand_collides(beside_finger, 0.1, margin=0.007)[0]
    assert not hand_collides(beside_finger, 0.1, margin=0.003)[0]


@pytest.mark.slow
def test_grasps_are_cached_by_content(tmp_path):
    model = build_object("061_foam_brick")
    a = cached_grasps(model, CFG, cache=tmp_path)
    assert len(list(tmp_path.glob("*.npz"))) == 1
    b = cached_grasps(model, CFG, cache=tmp_path)
    assert np.array_equal(a.poses, b.poses) and np.array_equal(a.scores, b.scores)


def test_the_closing_fingers_stop_at_whatever_is_first_in_their_way():
    rng = np.random.default_rng(0)
    plate = rng.uniform([-0.01, -0.005, -0.02], [0.01, 0.005, 0.0], (200, 3))  # 10 mm thick
    assert closing_width(plate[None])[0] == pytest.approx(0.01, abs=0.001)
    # a body 3 cm to one side, inside the open hand, meets its finger first
    body = rng.uniform([-0.01, -0.035, -0.02], [0.01, -0.03, 0.0], (200, 3))
    assert closing_width(np.concatenate([plate, body])[None])[0] > 0.035
    # behind the fingers' length or beside their depth it is out of their way
    behind = body + [0, 0, -0.06]
    assert closing_width(np.concatenate([plate, behind])[None])[0] == pytest.approx(0.01, abs=1e-3)
    assert closing_width(np.zeros((1, 0, 3)))[0] == 0.0


def test_no_mug_grasp_has_the_body_in_the_closing_fingers_way():
    # Without the closing check the best-ranked mug candidates were narrow pairs at the edge
    # of its foot, where the body fills the fingers' way: they slipped on every attempt.
    model = build_object("025_mug")
    grasps = compute_grasps(model, CFG)
    local = np.einsum(
        "kji,knj->kni", grasps.poses[:, :3, :3], model.points[None] - grasps.poses[:, None, :3, 3]
    )
    excess = closing_width(local) - grasps.widths
    # the check allows 20 mm on its sparser points; without it some exceed 45 mm
    assert grasps.feasible and np.all(excess < 0.03)
