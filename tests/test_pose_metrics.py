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
    # Errors 0, 2.5, 5 and 7.5 cm, and one failure. accuracy(th) steps up by 1/5 at each error,
    # so the normalised area is (1/5) * ((10 - 0) + (10 - 2.5) + (10 - 5) + (10 - 7.5)) / 10 = 0.5.
    errors = np.array([0.0, 0.025, 0.05, 0.075, np.inf])
    assert metrics.auc(errors, steps=10_000) == pytest.approx(0.5, abs=1e-3)
    assert metrics.auc(np.zeros(3)) == pytest.approx(1.0, abs=2e-3)
    assert metrics.auc(np.full(3, 0.2)) == 0.0
    assert metrics.share_below(errors, 0.02) == pytest.approx(0.2)
