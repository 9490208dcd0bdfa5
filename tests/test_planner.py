import mujoco
import numpy as np
import pytest

from grasp_demo.hands import FrankaHand
from grasp_demo.planning.planner import PlannerConfig, candidates_in_world, check_pose, like_tried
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
    from grasp_demo.planning.planner import GraspPlanner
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
    from grasp_demo.planning.planner import GraspPlanner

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


def test_after_a_failure_the_candidates_like_it_are_not_tried_again():
    def pose(pos, approach, closing):
        T = np.eye(4)
        z, y = np.asarray(approach, float), np.asarray(closing, float)
        T[:3, :3] = np.stack([np.cross(y, z), y, z], axis=1)
        T[:3, 3] = pos
        return T

    down, side = [0, 0, -1], [1, 0, 0]
    poses = np.stack(
        [
            pose([0, 0, 0.003], down, [0, 1, 0]),  # the one that failed
            pose([0, 0, 0.013], down, [0, -1, 0]),  # a centimetre deeper, jaws swapped: alike
            pose([0, 0.08, 0.003], down, [0, 1, 0]),  # 8 cm along: another place
            pose([0, 0, 0.003], down, [1, 0, 0]),  # closing across: another grasp
            pose([0, 0, 0.003], side, [0, 1, 0]),  # from the side
        ]
    )
    cfg = PlannerConfig()
    assert like_tried(poses, [0], cfg).tolist() == [True, True, False, False, False]
    # a round cup has no closing axis: the turn about the approach does not tell grasps apart
    assert like_tried(poses, [0], cfg, axisymmetric=True).tolist() == [
        True,
        True,
        False,
        True,
        False,
    ]
    assert not like_tried(poses, [], cfg).any()


def test_the_arm_keeps_clear_of_an_object_where_its_estimate_puts_it():
    from grasp_demo.control.controller import hand_collision_geoms
    from grasp_demo.planning.planner import GraspPlanner
    from scenes import build_scene

    scene = build_scene("ycb_table", seed=1, objects=("061_foam_brick",), hand="franka")
    planner = GraspPlanner(scene.model, scene.table_top_z)
    body = scene.objects[0].names.body
    home = scene.data.qpos.copy()
    tool = hand_collision_geoms(scene.model)
    assert planner.clear_of_objects(home, tool, [(body, scene.object_pose("061_foam_brick"))])
    # the same brick estimated to sit at the wrist: the arm would run into it there
    mujoco.mj_kinematics(scene.model, scene.data)
    at_wrist = np.eye(4)
    at_wrist[:3, 3] = scene.data.body("link7").xpos
    assert not planner.clear_of_objects(home, tool, [(body, at_wrist)])
    with pytest.raises(ValueError, match="not a free object"):
        planner.clear_of_objects(home, tool, [("link7", at_wrist)])


@pytest.mark.slow
def test_a_grasp_that_puts_the_wrist_on_the_object_itself_is_not_planned(resting_scene):
    from grasp_demo.control.controller import WRIST_BODIES, collision_geoms
    from grasp_demo.episodes.episode import Episode, EpisodeConfig
    from grasp_demo.planning.planner import GraspPlanner

    # The drill lying on its side, handle towards the arm (as on held-out table 3037): the
    # best-ranked grasp on its handle brings link 7 down onto the drill's body, where the arm
    # stalled three attempts in a row.
    drill = "035_power_drill"
    scene = resting_scene("franka", drill, [-0.0341, 0.0198, -0.5021, 0.8639])
    obj, pose = scene.objects[0], scene.object_pose(drill)
    planner = GraspPlanner(scene.model, scene.table_top_z)
    grasps, home = planner.hand.grasps(obj.model), scene.data.qpos.copy()
    wrist = collision_geoms(scene.model, WRIST_BODIES)

    def wrist_clear(plan) -> bool:
        q = planner.reachable(planner.reachable(home, plan.pregrasp), plan.grasp)
        return planner.clear_of_objects(q, wrist, [(obj.names.body, pose)])

    blind, _ = planner.plan(grasps, pose, [], home, obj=obj.model)
    plan, why = planner.plan(grasps, pose, [], home, obj=obj.model, body=obj.names.body)
    assert blind is not None and not wrist_clear(blind)
    assert plan is not None and wrist_clear(plan), why
    ep = Episode(EpisodeConfig(target=drill, max_attempts=1), scene=scene)
    record = ep.pick(drill)
    assert record.outcome == "success", record.reason


def test_the_robustness_test_is_asked_only_about_candidates_that_passed_the_cheaper_ones():
    from grasp_demo.planning.planner import GraspPlanner
    from scenes import build_scene

    scene = build_scene("ycb_table", seed=1, objects=("061_foam_brick",))
    planner = GraspPlanner(scene.model, scene.table_top_z)
    grasps = FrankaHand().grasps(scene.objects[0].model)
    pose = scene.object_pose("061_foam_brick")
    asked = []

    def nothing_robust(candidates: np.ndarray) -> np.ndarray:
        asked.append(candidates.copy())
        return np.zeros_like(candidates)

    plan, why = planner.plan(grasps, pose, [], scene.data.qpos.copy(), allowed=nothing_robust)
    assert plan is None and "depends on which pose is right" in why
    world = candidates_in_world(grasps, pose)
    from_below = -world[:, 2, 2] < np.cos(np.radians(PlannerConfig().max_tilt_deg))
    (candidates,) = asked
    assert from_below.any() and not candidates[from_below].any()
    assert f"depends on which pose is right: {int(candidates.sum())}" in why
    everything, _ = planner.plan(
        grasps, pose, [], scene.data.qpos.copy(), allowed=lambda c: np.ones_like(c)
    )
    assert everything is not None


def test_a_grasp_that_puts_the_hand_cameras_housing_on_the_table_is_not_planned():
    """The housing stands 7 cm to the hand's side (its x): a side approach 8 cm over the table
    with that side down puts it on the table, though the fingertips and the palm clear it; with
    that side up it clears the table."""
    from grasp_demo.planning.planner import GraspPlanner, _lowest_corner
    from scenes import build_scene

    scene = build_scene("ycb_table", seed=1, objects=("061_foam_brick",), hand="franka")
    planner = GraspPlanner(scene.model, scene.table_top_z)
    home = scene.data.qpos.copy()
    clear = {}
    for name, approach, x_axis in (
        ("housing down", [0, -1, 0], [0, 0, -1]),
        ("housing up", [0, 1, 0], [0, 0, 1]),
    ):
        side = np.eye(4)
        side[:3, 0], side[:3, 2] = x_axis, approach
        side[:3, 1] = np.cross(side[:3, 2], side[:3, 0])
        side[:3, 3] = [0.55, 0.0, scene.table_top_z + 0.08]
        lowest = _lowest_corner(side[None], FrankaHand.corners)[0]
        assert lowest > scene.table_top_z + FrankaHand.table_clearance, name
        q = planner.reachable(home, side)
        assert q is not None, name
        clear[name] = planner.clear_of_table(q, planner.above_table_geoms)
    assert clear == {"housing down": False, "housing up": True}
