import numpy as np
import pytest

from grasp_demo.hands import FrankaHand
from grasp_demo.planner import candidates_in_world, check_pose
from scenes.objects.object_set import ObjectSet


def test_a_mirror_image_pose_is_refused_with_the_reason():
    grasps = FrankaHand().grasps(ObjectSet.load(None).get("061_foam_brick"))
    mirror = np.diag([1.0, 1.0, -1.0, 1.0])
    with pytest.raises(ValueError, match="mirror image"):
        candidates_in_world(grasps, mirror)
    with pytest.raises(ValueError, match="not a rotation"):
        check_pose(np.diag([2.0, 1.0, 1.0, 1.0]))
    turn = np.eye(4)
    turn[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    world = candidates_in_world(grasps, turn)
    assert np.allclose(np.linalg.det(world[:, :3, :3]), 1.0)
