import numpy as np
import pytest

from grasp_demo.episode import Episode, EpisodeConfig
from grasp_demo.hands import FrankaHand, SuctionHand, make_hand
from grasp_demo.planner import candidates_in_world
from scenes.objects.object_set import ObjectSet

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


def test_the_seal_check_fails_where_there_is_nothing_to_seal_on(flat_box_scene):
    scene = flat_box_scene("suction")
    ep = Episode(EpisodeConfig(target=CRACKER, hand="suction"), scene=scene)
    from grasp_demo.controller import ControlFailure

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
