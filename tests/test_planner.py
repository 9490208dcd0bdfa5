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


@pytest.mark.parametrize("hand", ["franka", "suction"])
def test_a_pre_grasp_that_puts_the_wrist_on_the_table_is_not_planned(hand):
    from grasp_demo.planner import GraspPlanner
    from scenes import build_scene

    scene = build_scene("ycb_table", seed=1, objects=("061_foam_brick",), hand=hand)
    planner = GraspPlanner(scene.model, scene.table_top_z)
    home = scene.data.qpos.copy()
    assert planner.clear_of_table(home)
    # The TCP a centimetre above the table, approaching sideways (z along world y): the tool
    # and the wrist behind it reach down to the table top; 16 cm higher they clear it.
    side = np.eye(4)
    side[:3, :3] = [[1, 0, 0], [0, 0, 1], [0, -1, 0]]
    side[:3, 3] = [0.5, 0.0, scene.table_top_z + 0.01]
    low = planner.reachable(home, side)
    side[2, 3] += 0.15
    high = planner.reachable(home, side)
    assert low is not None and high is not None
    assert not planner.clear_of_table(low)
    assert planner.clear_of_table(high)


def test_the_cup_plans_on_an_upright_bowls_inside_bottom_a_few_millimetres_above_the_table(
    resting_scene,
):
    from grasp_demo.hands import SuctionHand
    from grasp_demo.planner import GraspPlanner

    scene = resting_scene("suction", "024_bowl", [1.0, 0, 0, 0])  # standing on its foot
    pose = scene.object_pose("024_bowl")
    hand = SuctionHand()
    planner = GraspPlanner(scene.model, scene.table_top_z, hand=hand)
    plan, why = planner.plan(
        hand.grasps(scene.objects[0].model),
        pose,
        [],
        scene.data.qpos.copy(),
        obj=scene.objects[0].model,
    )
    assert plan is not None, why
    # Straight down onto the bottom inside the bowl: its only flat patch for a 32 mm rim.
    assert plan.grasp[2, 2] < -0.95
    assert plan.grasp[2, 3] - scene.table_top_z < 0.01
