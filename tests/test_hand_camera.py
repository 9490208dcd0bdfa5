import cv2
import mujoco
import numpy as np
import pytest
import trimesh

from scenes import build_scene
from scenes.robot import build_robot_spec, names
from scenes.robot.hand_camera import DEFAULT, d405_depth_noise
from scenes.ycb_table import TABLE_TOP


def _flange_to_camera(robot: str, hand: str) -> np.ndarray:
    model = build_robot_spec(robot, hand).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    link7, cam = data.body(names.LINKS[7]), data.cam(names.HAND_CAMERA)
    T = np.eye(4)
    T[:3, :3] = link7.xmat.reshape(3, 3).T @ cam.xmat.reshape(3, 3)
    T[:3, 3] = link7.xmat.reshape(3, 3).T @ (cam.xpos - link7.xpos)
    return T


@pytest.mark.parametrize("hand", names.HANDS)
def test_the_hand_camera_sits_on_the_flange_beside_the_tool(robot, hand):
    """The same mount on the embedded and the Menagerie Panda, with either tool: 6.5 cm off
    the flange axis, 2 cm past its face, looking out along it."""
    T = _flange_to_camera(robot, hand)
    assert np.allclose(T, _flange_to_camera("embedded", "franka"), atol=1e-6)
    assert np.hypot(*T[:2, 3]) == pytest.approx(DEFAULT.offset, abs=1e-6)
    assert T[2, 3] == pytest.approx(0.107 + DEFAULT.height, abs=1e-6)
    forward = -T[:3, 2]  # MuJoCo's camera looks along its -z
    assert forward[2] > np.cos(np.radians(15))


def test_a_robot_without_the_hand_camera_has_none():
    model = build_robot_spec("embedded", "franka", hand_camera=False).compile()
    assert model.ncam == 0


@pytest.fixture(scope="module")
def scene_with_an_object_below_the_hand():
    """An object moved under the hand camera at the arm's home pose, the arm as it was."""
    with build_scene("ycb_table", seed=3, n_objects=3) as s:
        o = s.objects[0]
        cam = s.camera_pose(names.HAND_CAMERA)
        ahead = cam[:3, 3] + 0.22 * cam[:3, 2]  # 22 cm out along the optical axis
        joint = s.model.body(o.names.body).jntadr[0]
        adr = s.model.jnt_qposadr[joint]
        s.data.qpos[adr : adr + 3] = ahead
        mujoco.mj_forward(s.model, s.data)
        yield s


def test_hand_camera_depth_lies_on_the_posed_object_and_the_table(
    scene_with_an_object_below_the_hand,
):
    s = scene_with_an_object_below_the_hand
    frame = s.render(camera=names.HAND_CAMERA)
    assert frame.rgb.shape == (480, 640, 3)
    assert np.allclose(frame.camera_to_world, s.camera_pose(names.HAND_CAMERA))
    pts = frame.intrinsics.backproject(frame.depth)
    world = pts @ frame.camera_to_world[:3, :3].T + frame.camera_to_world[:3, 3]
    o = s.objects[0]
    gt = next(g for g in frame.objects if g.name == o.name)
    inner = cv2.erode(gt.mask_visible.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)
    assert inner.sum() > 2000  # well in view
    m2w = gt.model_to_world
    in_model = (world[inner] - m2w[:3, 3]) @ m2w[:3, :3]
    mesh = trimesh.Trimesh(o.model.vertices, o.model.faces, process=False)
    sample = in_model[:: max(1, len(in_model) // 1500)]
    _, dist, _ = trimesh.proximity.closest_point_naive(mesh, sample)
    assert dist.max() < 1e-3
    # The rest lies on the table top, on the floor beyond its edge, or on the fingers.
    background = (frame.segmentation == 0) & (frame.depth > 0)
    z = world[background, 2]
    on_table, on_floor = np.abs(z - TABLE_TOP) < 1e-3, np.abs(z) < 1e-3
    fingers = frame.depth[background] < 0.12
    assert on_table.sum() > 50_000 and fingers.sum() > 1000
    assert (on_table | on_floor | fingers).mean() > 0.99  # and the table's side, seen edge-on


def test_the_fixed_camera_is_still_the_default_and_an_unknown_camera_is_named(
    scene_with_an_object_below_the_hand,
):
    s = scene_with_an_object_below_the_hand
    assert s.intrinsics_of() == s.intrinsics
    assert s.intrinsics_of(names.HAND_CAMERA) == DEFAULT.intrinsics
    with pytest.raises(KeyError, match="no camera 'wrist'.*hand_rgbd"):
        s.render(camera="wrist")


def test_the_d405s_depth_reads_nothing_nearer_than_its_minimum_range():
    noise = d405_depth_noise()
    intr = DEFAULT.intrinsics
    depth = np.full((intr.height, intr.width), 0.2, np.float32)
    depth[:100] = 0.05  # nearer than 7 cm
    noisy = noise.apply(depth, intr, np.random.default_rng(0))
    assert (noisy[:100] == 0).all()
    far = noisy[200:]
    assert abs(np.median(far) - 0.2) < 1e-3 and 0 < far.std() < 2e-3
