"""Carrying a network's pose over to a model of the same object in another frame."""

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception.geometry.model_frames import carry_pose, frame_between
from scenes.objects.object_set import ObjectSet


def _moved(points, T):
    return points @ T[:3, :3].T + T[:3, 3]


def test_the_frame_of_a_moved_model_is_found_and_the_pose_carried_over():
    drill = ObjectSet.embedded().get("035_power_drill").points  # no symmetry to confuse it
    T_user = np.eye(4)  # the user's model: the same drill, turned and shifted
    T_user[:3, :3] = Rotation.from_euler("xyz", [90, 0, 35], degrees=True).as_matrix()
    T_user[:3, 3] = [0.02, -0.05, 0.01]
    user = _moved(drill, T_user)
    found = frame_between(user, drill)
    assert not found.same_frame and found.residual_m < 0.002
    # a rigid motion: a proper rotation, never scaled (the models are of one size)
    np.testing.assert_allclose(found.T[:3, :3] @ found.T[:3, :3].T, np.eye(3), atol=1e-9)
    assert np.linalg.det(found.T[:3, :3]) == pytest.approx(1.0, abs=1e-9)
    err = Rotation.from_matrix(found.T[:3, :3] @ T_user[:3, :3]).magnitude()
    assert np.degrees(err) < 1.0
    np.testing.assert_allclose(_moved(user, found.T), drill, atol=0.005)
    # the network's pose of its drill, carried over, puts the user's drill at the same place
    R = Rotation.from_euler("zyx", [10, 20, 30], degrees=True).as_matrix()
    t = np.array([0.1, 0.0, 0.8])
    R_user, t_user = carry_pose(R, t, found.T)
    np.testing.assert_allclose(user @ R_user.T + t_user, drill @ R.T + t, atol=0.005)


def test_a_model_in_the_trained_frame_needs_nothing():
    mug = ObjectSet.embedded().get("025_mug").points
    same = frame_between(mug, mug)
    assert same.same_frame and np.array_equal(same.T, np.eye(4))
