import numpy as np
import pytest

from grasp_demo.episodes.episode import Episode, EpisodeConfig, parse_hands
from grasp_demo.hands import FrankaHand, SuctionHand, make_hand
from grasp_demo.planning.planner import candidates_in_world
from grasp_demo.recording import read_recording
from scenes.objects.object_set import ObjectSet
from scenes.robot import names

CRACKER = "003_cracker_box"


def test_a_box_flat_on_the_table_is_picked_by_the_cup_and_not_by_the_franka_hand(flat_box_scene):
    franka = Episode(
        EpisodeConfig(target=CRACKER, max_attempts=1), scene=flat_box_scene("franka")
    ).pick(CRACKER)
    assert franka.outcome == "no grasp", franka.reason
    suction = Episode(
        EpisodeConfig(target=CRACKER, hand="suction", max_attempts=1),
        scene=flat_box_scene("suction"),
    ).pick(CRACKER)
    assert suction.outcome == "success", suction.reason
    assert suction.lift >= 0.10


def test_a_can_lying_on_its_side_is_picked_by_the_cup_on_its_curved_side(lying_can_scene):
    can = "002_master_chef_can"  # 10.2 cm across: no Franka grasp; its lids face sideways
    scene = lying_can_scene("suction")
    ep = Episode(EpisodeConfig(target=can, hand="suction", max_attempts=1), scene=scene)
    record = ep.pick(can)
    assert record.outcome == "success", record.reason
    assert record.lift >= 0.10
    approach = ep.hand.grasps(scene.objects[0].model).poses[record.grasp][:3, 2]
    assert abs(approach[2]) < 0.3  # into the side, across the can's axis (model z), not a lid


def test_the_seal_check_fails_where_there_is_nothing_to_seal_on(flat_box_scene):
    scene = flat_box_scene("suction")
    ep = Episode(EpisodeConfig(target=CRACKER, hand="suction"), scene=scene)
    from grasp_demo.control.controller import ControlFailure

    with pytest.raises(ControlFailure, match="no seal"):
        ep.hand.take(ep.ctl, scene.objects[0].names.body)  # at home, high above the box
    assert scene.data.ctrl[ep.ctl.suction_act] == 0.0  # the vacuum is off again


def test_the_cup_cannot_carry_a_heavy_object_by_an_edge_far_from_its_centre_of_mass():
    hand = SuctionHand()
    model = ObjectSet.load(None).get("021_bleach_cleanser")  # 1.1 kg
    pose = np.eye(4)
    down = np.diag([1.0, -1.0, -1.0])  # approach straight down
    world = np.tile(np.eye(4), (2, 1, 1))
    world[:, :3, :3] = down
    com = model.mass_properties.com
    world[0, :3, 3] = com + [0, 0, 0.05]  # over the centre of mass
    world[1, :3, 3] = com + [0.12, 0, 0.05]  # 12 cm beside it: the load peels the cup
    assert hand.can_hold(world, model, pose).tolist() == [True, False]


def test_the_franka_hand_does_not_carry_a_bottle_by_its_cap_far_from_its_centre_of_mass():
    hand = FrankaHand()
    model = ObjectSet.load(None).get("021_bleach_cleanser")  # 1.1 kg
    com = model.mass_properties.com
    world = np.tile(np.eye(4), (3, 1, 1))
    world[:, :3, :3] = np.diag([1.0, -1.0, -1.0])  # from above, closing along the world's y
    world[0, :3, 3] = com  # through the centre of mass: no torque
    world[1, :3, 3] = com + [0.12, 0, 0]  # 12 cm along x: the weight turns it about y
    world[2, :3, 3] = com + [0, 0.12, 0]  # 12 cm along the closing axis: the pads hold that
    twist = hand.twist(world, model, np.eye(4))
    weight = model.info.mass_kg * 9.81
    assert twist == pytest.approx([0.0, 0.12 * weight, 0.0], abs=1e-9)
    assert hand.can_hold(world, model, np.eye(4)).tolist() == [True, False, True]


def test_the_cup_is_turned_about_its_axis_to_suit_the_arm():
    hand = SuctionHand()
    grasps = hand.grasps(ObjectSet.load(None).get(CRACKER))
    world = candidates_in_world(grasps, np.eye(4), axisymmetric=True)
    assert np.allclose(world[:, :3, 2], grasps.poses[:, :3, 2])  # the approach is kept
    # x as near the home x (+y) as the approach allows
    assert np.all(world[:, 1, 0] >= np.sqrt(np.clip(1 - grasps.poses[:, 1, 2] ** 2, 0, 1)) - 1e-9)
    assert np.allclose(np.linalg.det(world[:, :3, :3]), 1.0)


def test_hands_by_name():
    assert isinstance(make_hand("franka"), FrankaHand)
    assert isinstance(make_hand("suction"), SuctionHand)
    with pytest.raises(ValueError, match="unknown hand"):
        make_hand("magnet")


def test_a_tool_change_keeps_the_world_as_it_is(flat_box_scene):
    franka = flat_box_scene("franka")
    name = franka.objects[0].name
    cup = franka.with_hand("suction")
    assert cup.hand == "suction" and cup.data.time == franka.data.time
    assert np.allclose(cup.object_pose(name), franka.object_pose(name))  # moved by the test
    arm = [franka.model.joint(j).qposadr[0] for j in names.ARM_JOINTS]
    arm_cup = [cup.model.joint(j).qposadr[0] for j in names.ARM_JOINTS]
    assert np.allclose(cup.data.qpos[arm_cup], franka.data.qpos[arm])
    assert np.allclose(cup.camera_pose(), franka.camera_pose())  # the same camera, table, light


def test_the_franka_hand_mounted_again_after_the_cup_is_open_and_stays_open(flat_box_scene):
    # The hand's gripper actuator is not in the cup's model: it must come back at its open home
    # control, not at zero, or the fingers close on the way to the next grasp.
    import mujoco

    back = flat_box_scene("franka").with_hand("suction").with_hand("franka")
    m, d = back.model, back.data
    gripper = m.actuator(names.GRIPPER_ACTUATOR).id
    assert d.ctrl[gripper] == pytest.approx(names.GRIPPER_CTRL_OPEN)
    fingers = [m.joint(j).qposadr[0] for j in names.FINGER_JOINTS]
    mujoco.mj_step(m, d, nstep=500)  # a second of physics
    assert np.allclose(d.qpos[fingers], names.FINGER_OPEN, atol=2e-3)


def test_the_cup_takes_over_what_the_franka_hand_left(flat_box_scene, tmp_path):
    path = tmp_path / "change.rrd"
    ep = Episode(
        EpisodeConfig(target=CRACKER, hand="franka+suction", record=path),
        scene=flat_box_scene("franka"),
    )
    (record,) = ep.run().picks
    assert record.outcome == "success" and record.hand == "suction", record.reason
    assert record.earlier and record.earlier[0].startswith("franka: no grasp")
    assert record.earlier_grasps == [None]  # the hand had no candidate to execute
    assert record.first_attempt == "success"  # the hand never attempted: the cup's was first
    rec = read_recording(path)
    for body in (names.SUCTION_TOOL, names.SUCTION_CUP, names.HAND):
        assert any(m.startswith(f"/world/robot/{body}/") for m in rec.meshes), body


def test_hands_joined_by_plus_are_tool_changes_in_order():
    assert parse_hands("franka+suction") == ["franka", "suction"]
    with pytest.raises(ValueError, match="unknown hand 'franka\\+franka'"):
        parse_hands("franka+franka")
    with pytest.raises(ValueError, match="unknown hand 'gripper'"):
        parse_hands("gripper")
