import mujoco
import numpy as np
import pytest

from scenes.robot import build_robot_spec, names
from scenes.robot.panda import FLANGE, HAND_YAW, PANDA_DH, TCP_OFFSET, build_panda_spec
from scenes.robot.write import main as write_main


def _compiled(robot: str):
    model = build_robot_spec(robot).compile()
    data = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, data, model.key(names.HOME_KEY).id)
    mujoco.mj_forward(model, data)
    return model, data


def _dh(a, d, alpha, theta):
    """Craig's modified DH: RotX(alpha) TransX(a) RotZ(theta) TransZ(d), as 4x4."""
    ca, sa, ct, st = np.cos(alpha), np.sin(alpha), np.cos(theta), np.sin(theta)
    return np.array(
        [
            [ct, -st, 0, a],
            [st * ca, ct * ca, -sa, -sa * d],
            [st * sa, ct * sa, ca, ca * d],
            [0, 0, 0, 1],
        ]
    )


def test_forward_kinematics_follow_the_published_dh_table():
    model, data = _compiled("embedded")
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = np.array([rng.uniform(*row.limits) for row in PANDA_DH])
        data.qpos[:7] = q
        mujoco.mj_kinematics(model, data)
        T = np.eye(4)
        for i, row in enumerate(PANDA_DH):
            T = T @ _dh(row.a, row.d, row.alpha, q[i])
            body = data.body(f"link{i + 1}")
            assert body.xpos == pytest.approx(T[:3, 3], abs=1e-9)
            assert body.xmat.reshape(3, 3) == pytest.approx(T[:3, :3], abs=1e-9)
        hand = T @ _dh(FLANGE.a, FLANGE.d, FLANGE.alpha, HAND_YAW)
        tcp = hand @ np.array([0, 0, TCP_OFFSET, 1])
        assert data.site(names.TCP_SITE).xpos == pytest.approx(tcp[:3], abs=1e-9)


def test_joint_limits_are_franka_s():
    model, _ = _compiled("embedded")
    for i, row in enumerate(PANDA_DH):
        assert model.joint(f"joint{i + 1}").range == pytest.approx(row.limits)


def _names(model, obj, count):
    return sorted(mujoco.mj_id2name(model, obj, i) for i in range(count))


def test_same_element_names_as_the_menagerie(menagerie_root):
    ours, _ = _compiled("embedded")
    theirs, _ = _compiled("menagerie")
    for obj, count in (
        (mujoco.mjtObj.mjOBJ_BODY, "nbody"),
        (mujoco.mjtObj.mjOBJ_JOINT, "njnt"),
        (mujoco.mjtObj.mjOBJ_ACTUATOR, "nu"),
        (mujoco.mjtObj.mjOBJ_SITE, "nsite"),
        (mujoco.mjtObj.mjOBJ_KEY, "nkey"),
        (mujoco.mjtObj.mjOBJ_TENDON, "ntendon"),
    ):
        assert _names(ours, obj, getattr(ours, count)) == _names(
            theirs, obj, getattr(theirs, count)
        )


def test_kinematics_agree_with_the_menagerie(menagerie_root):
    ours, d1 = _compiled("embedded")
    theirs, d2 = _compiled("menagerie")
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = np.array([rng.uniform(*row.limits) for row in PANDA_DH])
        for m, d in ((ours, d1), (theirs, d2)):
            d.qpos[:7] = q
            mujoco.mj_kinematics(m, d)
        # The Menagerie puts its TCP 0.35 mm further out (0.10375 vs Franka's 0.1034 m).
        assert d1.site(names.TCP_SITE).xpos == pytest.approx(d2.site(names.TCP_SITE).xpos, abs=5e-4)
        r1, r2 = (
            d1.site(names.TCP_SITE).xmat.reshape(3, 3),
            d2.site(names.TCP_SITE).xmat.reshape(3, 3),
        )
        angle = np.degrees(np.arccos(np.clip((np.trace(r1.T @ r2) - 1) / 2, -1, 1)))
        assert angle < 0.1


def test_gravity_compensation_holds_the_home_pose(robot):
    model, data = _compiled(robot)
    start = data.site(names.TCP_SITE).xpos.copy()
    mujoco.mj_step(model, data, nstep=int(2.0 / model.opt.timestep))
    assert np.linalg.norm(data.site(names.TCP_SITE).xpos - start) < 1e-3


def _lift_scene(robot: str, mass: float, width: float):
    """The Panda at home over a box of `mass` kg standing on a pedestal between its open fingers."""
    spec = build_robot_spec(robot)
    model, data = _compiled(robot)
    tcp = data.site(names.TCP_SITE).xpos.copy()
    hand = data.body(names.HAND).xmat.reshape(3, 3)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, hand.ravel())
    height = 0.08
    spec.worldbody.add_geom(
        name="pedestal",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.03, 0.03, 0.1],
        pos=[tcp[0], tcp[1], tcp[2] - height / 2 + 0.015 - 0.1],
    )
    box = spec.worldbody.add_body(
        name="box", pos=[tcp[0], tcp[1], tcp[2] + 0.015], quat=quat.tolist()
    )
    box.add_freejoint()
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, width / 2, height / 2], mass=mass)
    for key in list(spec.keys):
        spec.delete(key)
    model = spec.compile()
    data = mujoco.MjData(model)
    data.qpos[:7] = names.HOME_ARM_QPOS
    data.qpos[7:9] = names.FINGER_OPEN
    data.ctrl[:7] = names.HOME_ARM_QPOS
    data.ctrl[7] = names.GRIPPER_CTRL_OPEN
    mujoco.mj_forward(model, data)
    return model, data


def _move_tcp_up(model, data, dz: float, seconds: float):
    """Damped least-squares steps of the arm's position servos that raise the TCP by dz."""
    site = model.site(names.TCP_SITE).id
    steps = int(seconds / model.opt.timestep)
    target = data.site(names.TCP_SITE).xpos.copy() + [0, 0, dz]
    start = data.site(names.TCP_SITE).xpos.copy()
    q_cmd = data.qpos[:7].copy()
    jp, jr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    for k in range(steps):
        goal = start + (target - start) * min(1.0, (k + 1) / (0.8 * steps))
        mujoco.mj_jacSite(model, data, jp, jr, site)
        J = np.vstack([jp[:, :7], jr[:, :7]])
        err = np.concatenate([goal - data.site(names.TCP_SITE).xpos, np.zeros(3)])
        q_cmd = data.qpos[:7] + J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(6), err)
        data.ctrl[:7] = q_cmd
        mujoco.mj_step(model, data)


def test_gripper_lifts_600_grams_without_slipping(robot):
    model, data = _lift_scene(robot, mass=0.6, width=0.05)
    mujoco.mj_step(model, data, nstep=150)
    data.ctrl[7] = 0.0  # close
    mujoco.mj_step(model, data, nstep=400)
    box = data.body("box")
    offset0 = box.xpos - data.site(names.TCP_SITE).xpos
    z0, tcp0 = box.xpos[2], data.site(names.TCP_SITE).xpos[2]
    _move_tcp_up(model, data, 0.15, seconds=1.5)
    mujoco.mj_step(model, data, nstep=1000)  # hold 2 s
    slip = np.linalg.norm(box.xpos - data.site(names.TCP_SITE).xpos - offset0)
    print(
        f"lift {box.xpos[2] - z0:.4f} m, hand {data.site(names.TCP_SITE).xpos[2] - tcp0:.4f} m, "
        f"slip {slip * 1000:.2f} mm"
    )
    assert box.xpos[2] - z0 > 0.13
    assert slip < 0.002


def test_write_command_writes_a_loadable_mjcf(tmp_path, capsys):
    write_main(["--out", str(tmp_path)])
    model = mujoco.MjModel.from_xml_path(str(tmp_path / "panda.xml"))
    assert model.nq == build_panda_spec().compile().nq == 9
    with pytest.raises(SystemExit):
        write_main(["--out", str(tmp_path)])  # refuses to overwrite
