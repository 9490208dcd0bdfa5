import numpy as np

from grasp_demo.planning.suction_grasps import compute_suction_grasps, cup_collides
from scenes.objects.object_set import ObjectSet


def _model(name):
    return ObjectSet.load(None).get(name)


def test_suction_points_of_a_box_lie_on_its_faces_with_the_approach_into_the_face():
    model = _model("003_cracker_box")
    grasps = compute_suction_grasps(model)
    assert len(grasps) > 100
    half = model.extents / 2
    centre = (model.vertices.max(0) + model.vertices.min(0)) / 2
    local = grasps.poses[:, :3, 3] - centre
    # every candidate lies on one of the six faces, and approaches along that face's inward normal
    on_face = np.abs(np.abs(local) - half) < 0.002
    assert on_face.any(1).all()
    axis = np.argmax(on_face, axis=1)
    approach = grasps.poses[np.arange(len(grasps)), :, 2]
    inward = -np.sign(local[np.arange(len(grasps)), axis])
    assert np.all(approach[np.arange(len(grasps)), axis] * inward > 0.98)
    # and far enough from the edges for the cup's rim
    for k in range(3):
        on = axis == k
        other = [j for j in range(3) if j != k]
        assert np.all(np.abs(local[on][:, other]) <= half[other] - 0.015)


def test_the_scores_prefer_points_over_the_centre_of_mass():
    model = _model("003_cracker_box")
    grasps = compute_suction_grasps(model)
    com = model.mass_properties.com
    axis = grasps.poses[:, :3, 2]
    off = np.linalg.norm(np.cross(com - grasps.poses[:, :3, 3], axis), axis=1)
    assert np.all(np.diff(grasps.scores) <= 1e-12)  # best first
    assert off[: len(off) // 10].mean() < off[-len(off) // 10 :].mean()


def test_a_can_side_gives_suction_points_within_the_lips_reach():
    model = _model("002_master_chef_can")  # 51 mm radius: the rim stands 3.7 mm off it at most
    grasps = compute_suction_grasps(model)
    approach = grasps.poses[:, :3, 2]
    side = np.abs(approach[:, 2]) < 0.2  # across the axis (model z), into the side
    assert side.sum() > 100
    centre = (model.vertices.max(0) + model.vertices.min(0)) / 2
    radial = grasps.poses[side, :2, 3] - centre[:2]
    inward = -radial / np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.all(np.einsum("ki,ki->k", approach[side, :2], inward) > 0.95)


def test_thin_and_curved_objects_have_no_suction_point():
    # narrower than the cup, or curved beyond what its lip reaches
    for name in ("040_large_marker", "011_banana"):
        assert len(compute_suction_grasps(_model(name))) == 0


def test_the_tool_collides_behind_the_cup_face_only():
    in_front = np.array([[[0.0, 0.0, 0.01]]])  # the object under the cup
    behind = np.array([[[0.0, 0.01, -0.05]]])  # where the shaft is
    beside = np.array([[[0.05, 0.0, -0.05]]])
    assert not cup_collides(in_front, 0.1)[0]
    assert cup_collides(behind, 0.1)[0]
    assert not cup_collides(beside, 0.1)[0]
    # with a margin, as for another object, what lies under the cup's face collides too
    assert cup_collides(np.array([[[0.0, 0.0, 0.002]]]), 0.1, margin=0.007)[0]
