import mujoco
import numpy as np
import pytest

from scenes import build_scene
from scenes.errors import SceneError
from scenes.robot import build_robot_spec, names
from scenes.robot.suction_cup import DEFAULT, rim_offsets


def test_the_cup_replaces_the_franka_hand_and_keeps_the_arm_names(robot):
    model = build_robot_spec(robot, hand="suction").compile()
    find = lambda kind, n: mujoco.mj_name2id(model, kind, n)  # noqa: E731
    for gone in (names.HAND, *names.FINGERS):
        assert find(mujoco.mjtObj.mjOBJ_BODY, gone) < 0
    assert find(mujoco.mjtObj.mjOBJ_ACTUATOR, names.GRIPPER_ACTUATOR) < 0
    assert find(mujoco.mjtObj.mjOBJ_TENDON, names.FINGER_TENDON) < 0
    for kept in names.ARM_ACTUATORS + (names.SUCTION_ACTUATOR,):
        assert find(mujoco.mjtObj.mjOBJ_ACTUATOR, kept) >= 0
    assert model.nq == 7 and model.nu == 8
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(names.HOME_KEY).id)
    mujoco.mj_forward(model, data)
    assert np.allclose(data.qpos, names.HOME_ARM_QPOS)
    assert model.actuator(names.SUCTION_ACTUATOR).trntype == mujoco.mjtTrn.mjTRN_BODY


def test_the_tool_centre_point_looks_down_from_the_same_place_as_the_hands():
    tcps = []
    for hand in names.HANDS:
        model = build_robot_spec("embedded", hand=hand).compile()
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, model.key(names.HOME_KEY).id)
        mujoco.mj_forward(model, data)
        site = data.site(names.TCP_SITE)
        tcps.append((site.xpos.copy(), site.xmat.reshape(3, 3).copy()))
    (p_franka, r_franka), (p_cup, r_cup) = tcps
    assert np.allclose(r_franka, r_cup, atol=1e-9)  # the same orientation: the planner's frame
    assert r_cup[2, 2] == pytest.approx(-1.0)  # z out of the cup points down at home
    assert np.linalg.norm(p_franka - p_cup) < 0.01  # TCPs within a centimetre of each other


def test_the_rim_lies_in_the_cup_face():
    rim = rim_offsets()
    assert len(rim) == DEFAULT.rim_spheres
    assert np.allclose(np.linalg.norm(rim[:, :2], axis=1), DEFAULT.rim_radius)
    assert np.allclose(rim[:, 2] + DEFAULT.sphere_radius, 0.0)  # sphere bottoms at z = 0


def test_an_unknown_hand_is_refused_by_name():
    with pytest.raises(SceneError, match="unknown hand 'vacuum'.*franka, suction"):
        build_robot_spec("embedded", hand="vacuum")


def test_a_scene_with_the_cup_places_its_objects_as_with_the_hand():
    a = build_scene("ycb_table", seed=4, n_objects=3)
    b = build_scene("ycb_table", seed=4, n_objects=3, hand="suction")
    assert b.hand == "suction" and a.hand == "franka"
    assert [o.name for o in a.objects] == [o.name for o in b.objects]
    for o in a.objects:  # the same draw; the settled poses agree to physics' precision
        assert np.allclose(a.object_pose(o.name)[:3, 3], b.object_pose(o.name)[:3, 3], atol=2e-3)
