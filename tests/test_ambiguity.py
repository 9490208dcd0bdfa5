"""Grasps for an ambiguous pose: those that hold at every hypothesis still in the running."""

import numpy as np

from grasp_demo.planning.ambiguity import AmbiguityConfig, rivals, robust
from grasp_demo.planning.grasps import cached_grasps
from perception.verification.score import Score
from perception.verification.verifier import Hypothesis, Verification
from scenes import ObjectSet

CFG = AmbiguityConfig()


def _turned(R: np.ndarray, axis: int, degrees: float) -> np.ndarray:
    from scipy.spatial.transform import Rotation

    return R @ Rotation.from_rotvec(np.radians(degrees) * np.eye(3)[axis]).as_matrix()


def _verification(R, t, R_rival, score=1.5, rival_score=1.4, t_rival=None) -> Verification:
    hyps = [
        Hypothesis(R, t, Score(score, 0, 0, 0), "start"),
        Hypothesis(R_rival, t if t_rival is None else t_rival, Score(rival_score, 0, 0, 0), "x"),
    ]
    return Verification(R, t, score, score - rival_score, False, hyps)


def test_a_can_turned_about_its_axis_keeps_its_side_grasps():
    can = ObjectSet.embedded().get("005_tomato_soup_can")
    grasps = cached_grasps(can)
    R, t = np.eye(3), np.array([0.5, 0.0, 0.8])
    v = _verification(R, t, _turned(R, 2, 90))  # the label turned a quarter about the axis
    others = rivals(v, np.eye(4), can.points, CFG)
    assert len(others) == 1  # a different pose: the turn moves the model points
    pose = np.eye(4)
    pose[:3, 3] = t
    keep = robust(grasps, pose, others, CFG)
    side = np.abs(grasps.poses[:, 2, 2]) < 0.3  # approach across the axis
    assert keep[side].mean() > 0.8  # the can's shape does not care how it is turned


def test_a_mug_whose_handle_side_is_in_doubt_is_not_grasped_by_the_handle():
    mug = ObjectSet.embedded().get("025_mug")
    grasps = cached_grasps(mug)
    # The model's body is a cylinder about z through x = -16 mm; the handle sticks out along +x.
    axis = np.array([-0.016, 0.0, 0.0])
    R, t = np.eye(3), np.zeros(3)
    R_rival = _turned(R, 2, 180)  # the mug turned half about its body: the handle opposite
    v = _verification(R, t, R_rival, t_rival=axis - R_rival @ axis)
    others = rivals(v, np.eye(4), mug.points, CFG)
    assert len(others) == 1
    keep = robust(grasps, np.eye(4), others, CFG)
    on_handle = grasps.poses[:, 0, 3] > 0.03
    assert on_handle.sum() > 10 and not keep[on_handle].any()
    assert keep[~on_handle].sum() > 50  # the body's grasps remain


def test_twins_of_the_same_pose_are_not_rivals():
    box = ObjectSet.embedded().get("004_sugar_box")
    R, t = np.eye(3), np.zeros(3)
    v = _verification(R, t, R, rival_score=1.45)
    assert rivals(v, np.eye(4), box.points, CFG) == []
    far = _verification(R, t, _turned(R, 2, 180), rival_score=1.0)  # out of the running
    assert rivals(far, np.eye(4), box.points, CFG) == []


def _robust_by_loop(grasps, pose, others, cfg, axisymmetric):
    """The definition, candidate by candidate: a neighbour within the position tolerance whose
    approach (and, for a parallel-jaw hand, closing axis either way) is within the angle."""
    cos = np.cos(np.radians(cfg.angle_deg))
    keep = np.ones(len(grasps), bool)
    for other in others:
        local = np.linalg.inv(other)[None] @ pose[None] @ grasps.poses
        for k in np.flatnonzero(keep):
            near = np.linalg.norm(grasps.poses[:, :3, 3] - local[k, :3, 3], axis=1) <= cfg.position
            ok = near & (grasps.poses[:, :3, 2] @ local[k, :3, 2] >= cos)
            if not axisymmetric:
                ok &= np.abs(grasps.poses[:, :3, 1] @ local[k, :3, 1]) >= cos
            keep[k] = ok.any()
    return keep


def test_robust_keeps_exactly_the_grasps_its_definition_keeps():
    from scipy.spatial.transform import Rotation

    from grasp_demo.planning.grasps import GraspSet

    rng = np.random.default_rng(0)
    poses = np.tile(np.eye(4), (400, 1, 1))
    poses[:, :3, :3] = Rotation.random(400, random_state=1).as_matrix()
    poses[:, :3, 3] = rng.uniform(-0.03, 0.03, (400, 3))
    poses[200:] = poses[:200]  # twins, a few degrees and millimetres apart
    poses[200:, :3, :3] = (
        Rotation.from_rotvec(rng.normal(0, 0.2, (200, 3))).as_matrix() @ (poses[200:, :3, :3])
    )
    poses[200:, :3, 3] += rng.normal(0, 0.005, (200, 3))
    grasps = GraspSet(poses, np.zeros(400), np.ones(400))
    others = []
    for angle in (5.0, 15.0, 180.0):
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("z", angle, degrees=True).as_matrix()
        T[:3, 3] = [0.003, 0, 0]
        others.append(T)
    for axisymmetric in (False, True):
        fast = robust(grasps, np.eye(4), others[:2], CFG, axisymmetric)
        assert np.array_equal(
            fast, _robust_by_loop(grasps, np.eye(4), others[:2], CFG, axisymmetric)
        )
        assert 0 < fast.sum() < len(fast)  # a case that tells the two apart


def test_robust_among_a_subset_answers_as_over_all_and_false_elsewhere():
    # The planner asks only about the candidates its cheaper tests left: their answers must be
    # those of the whole set, the rest marked not robust.
    can = ObjectSet.embedded().get("005_tomato_soup_can")
    grasps = cached_grasps(can)
    pose = np.eye(4)
    pose[:3, 3] = [0.5, 0.0, 0.8]
    v = _verification(np.eye(3), pose[:3, 3], _turned(np.eye(3), 2, 90))
    others = rivals(v, np.eye(4), can.points, CFG)
    among = np.random.default_rng(3).random(len(grasps)) < 0.3
    full = robust(grasps, pose, others, CFG)
    part = robust(grasps, pose, others, CFG, among=among)
    assert np.array_equal(part[among], full[among])
    assert not part[~among].any()
    assert 0 < full[among].sum() < among.sum() or full[among].all()
    assert not robust(grasps, pose, others, CFG, among=np.zeros(len(grasps), bool)).any()
