import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception.geometry import metrics

RNG = np.random.default_rng(0)
PTS = RNG.uniform(-0.05, 0.05, (500, 3))


def _rand_pose(rng):
    return Rotation.random(random_state=rng).as_matrix(), rng.uniform(-0.2, 0.2, 3)


def test_errors_vanish_at_the_true_pose():
    R, t = _rand_pose(RNG)
    assert metrics.add(R, t, R, t, PTS) == 0.0
    assert metrics.adds(R, t, R, t, PTS) == 0.0
    assert metrics.rotation_error_deg(R, R) == pytest.approx(0.0, abs=1e-5)
    assert metrics.translation_error(t, t) == 0.0


def test_adds_never_exceeds_add():
    rng = np.random.default_rng(1)
    for _ in range(50):
        (R1, t1), (R2, t2) = _rand_pose(rng), _rand_pose(rng)
        assert metrics.adds(R1, t1, R2, t2, PTS) <= metrics.add(R1, t1, R2, t2, PTS) + 1e-12


def test_a_pure_translation_moves_every_point_by_its_length():
    R = np.eye(3)
    assert metrics.add(R, [0.01, 0, 0], R, [0, 0, 0], PTS) == pytest.approx(0.01)
    assert metrics.translation_error([0.03, 0.04, 0], [0, 0, 0]) == pytest.approx(0.05)


def test_a_symmetric_object_rotated_about_its_axis_scores_zero_adds():
    # A cylinder's points, sampled with 36-fold symmetry about z.
    a = np.radians(np.arange(0, 360, 10))
    z = np.linspace(-0.05, 0.05, 11)
    ring = np.stack([0.03 * np.cos(a), 0.03 * np.sin(a)], 1)
    pts = np.array([[x, y, h] for h in z for x, y in ring])
    Rz = Rotation.from_euler("z", 40, degrees=True).as_matrix()
    R, t = _rand_pose(np.random.default_rng(2))
    assert metrics.adds(R @ Rz, t, R, t, pts) == pytest.approx(0.0, abs=1e-12)
    assert metrics.add(R @ Rz, t, R, t, pts) > 0.01
    assert metrics.rotation_error_deg(R @ Rz, R) == pytest.approx(40.0)


def test_auc_of_a_hand_built_error_list():
    # Errors 0, 2.5, 5 and 7.5 cm, and one failure (inf). The toolbox's curve takes on each
    # interval (d_(i-1), d_i] the accuracy a_i reached at its right end: 2/5 on (0, 2.5] (the
    # errors 0 and 2.5 cm), 3/5 on (2.5, 5], 4/5 on (5, 7.5] and on (7.5, 10] cm, so the
    # normalised area is 2.5 * (2 + 3 + 4 + 4) / 5 / 10 = 0.65 (a strict-threshold integral,
    # counting an error only once the threshold passes it, gives 0.5).
    errors = np.array([0.0, 0.025, 0.05, 0.075, np.inf])
    assert metrics.auc(errors) == pytest.approx(0.65, abs=1e-12)
    # Order does not matter; an error beyond 10 cm or NaN is a failure like inf.
    assert metrics.auc(errors[::-1]) == pytest.approx(0.65, abs=1e-12)
    assert metrics.auc(np.array([0.0, 0.025, 0.05, 0.075, 0.3])) == pytest.approx(0.65)
    assert metrics.auc(np.array([0.0, 0.025, 0.05, 0.075, np.nan])) == pytest.approx(0.65)
    # Two errors of 2 and 4 cm: 1/2 on (0, 2], 1 on (2, 10] -> (2 * 0.5 + 8 * 1) / 10.
    assert metrics.auc(np.array([0.02, 0.04])) == pytest.approx(0.9, abs=1e-12)
    assert metrics.auc(np.zeros(3)) == pytest.approx(1.0, abs=1e-12)
    assert metrics.auc(np.full(3, 0.2)) == 0.0
    assert metrics.share_below(errors, 0.02) == pytest.approx(0.2)


@pytest.mark.parametrize(
    "many, one", [(metrics.add_many, metrics.add), (metrics.adds_many, metrics.adds)]
)
def test_the_many_pose_errors_are_the_error_against_each_pose(many, one):
    rng = np.random.default_rng(2)
    R, t = _rand_pose(rng)
    others = [_rand_pose(rng) for _ in range(7)] + [(R, t)]
    Rs, ts = np.stack([o[0] for o in others]), np.stack([o[1] for o in others])
    errors = many(R, t, Rs, ts, PTS)
    one_by_one = [one(R, t, R2, t2, PTS) for R2, t2 in others]
    np.testing.assert_allclose(errors, one_by_one, rtol=1e-12, atol=1e-15)
    assert errors[-1] == 0.0
    # ADD-S is never more than ADD.
    assert (metrics.add_many(R, t, Rs, ts, PTS) >= metrics.adds_many(R, t, Rs, ts, PTS)).all()


def test_rotation_error_up_to_turns_forgives_the_turns_and_nothing_else():
    half = Rotation.from_euler("z", 180, degrees=True).as_matrix()
    R_gt = Rotation.random(random_state=3).as_matrix()
    # The truth turned by the shape's half turn: a full error alone, none up to the turn.
    assert metrics.rotation_error_deg(R_gt @ half, R_gt) == pytest.approx(180.0, abs=1e-4)
    assert metrics.rotation_error_up_to_turns_deg(R_gt @ half, R_gt, [half]) == pytest.approx(
        0.0, abs=1e-4
    )
    # A turn the shape does not have stays an error; no turns: the plain rotation error.
    tilt = Rotation.from_euler("x", 30, degrees=True).as_matrix()
    assert metrics.rotation_error_up_to_turns_deg(R_gt @ tilt, R_gt, [half]) == pytest.approx(
        30.0, abs=1e-4
    )
    assert metrics.rotation_error_up_to_turns_deg(R_gt @ tilt, R_gt, []) == pytest.approx(
        metrics.rotation_error_deg(R_gt @ tilt, R_gt)
    )
