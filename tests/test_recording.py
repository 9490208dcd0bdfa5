"""Recordings read back with rerun's own reader: the textured meshes, the robot's geometry over
time, the layout, the hypotheses; and the recording agrees with itself (the depth, back-projected
through the logged pinhole and camera pose, lands on the logged meshes)."""

import numpy as np
import pytest
import trimesh
from scipy.spatial.transform import Rotation

from grasp_demo.episodes.episode import Episode, EpisodeConfig
from grasp_demo.recording import read_recording
from grasp_demo.recording.layout import VIEW_NAMES
from grasp_demo.recording.reader import component
from grasp_demo.recording.recorder import summary_markdown, wireframe
from scenes import build_scene
from scenes.robot import names as robot_names

SEED, TARGET = 3, "061_foam_brick"


@pytest.fixture(scope="module")
def episode(tmp_path_factory):
    """One pick on a full scene, verified poses from ICP (no network), oracle masks."""
    path = tmp_path_factory.mktemp("rec") / "episode.rrd"
    scene = build_scene("ycb_table", seed=SEED)
    names = [o.name for o in scene.objects]
    cfg = EpisodeConfig(seed=SEED, target=TARGET, pose_source="icp+verify", record=path)
    result = Episode(cfg, scene=scene).run()
    return path, read_recording(path), names, result


def _mat(values) -> np.ndarray:
    return np.asarray(values, float).reshape(3, 3).T  # rerun stores 3x3 matrices column-major


def _pose(path, entity, step=None) -> np.ndarray:
    """The entity's transform as logged last at or before `step` (static when it has no time)."""
    rows = component(path, entity, "Transform3D:translation")
    mats = component(path, entity, "Transform3D:mat3x3")  # or, for series, quaternions (xyzw)
    quats = component(path, entity, "Transform3D:quaternion")
    k = max(i for i, (t, _) in enumerate(rows) if step is None or t.get("step", 0) <= step)
    T = np.eye(4)
    T[:3, 3] = rows[k][1][0]
    if mats:
        T[:3, :3] = _mat(mats[k][1][0])
    else:
        T[:3, :3] = Rotation.from_quat(quats[k][1][0]).as_matrix()
    return T


def _static_mesh(path, entity) -> trimesh.Trimesh:
    ((_, v),) = component(path, entity, "Mesh3D:vertex_positions")
    ((_, f),) = component(path, entity, "Mesh3D:triangle_indices")
    return trimesh.Trimesh(np.asarray(v, float), np.asarray(f), process=False)


def test_objects_are_textured_meshes_and_the_robot_has_its_geometry(episode):
    path, rec, names, _ = episode
    for name in names:
        mesh = rec.meshes[f"/world/objects/{name}/mesh"]
        assert mesh["textured"] and mesh["vertices"] > 8, name
    for body in robot_names.LINKS + (robot_names.HAND, *robot_names.FINGERS):  # Franka hand
        assert any(m.startswith(f"/world/robot/{body}/") for m in rec.meshes), body
    assert "/world/table/table_top" in rec.meshes and "/world/floor" in rec.meshes


def test_the_robot_and_the_object_move_over_time(episode):
    path, rec, _, result = episode
    hand = component(path, "/world/robot/hand", "Transform3D:translation")
    assert len(hand) > 100 and rec.frames("/world/robot/hand") == len(hand)
    xyz = np.array([v[0] for _, v in hand])
    assert np.ptp(xyz, axis=0).max() > 0.10  # the hand travelled to the object and back
    lift = component(path, f"/world/objects/{TARGET}", "Transform3D:translation")
    z = np.array([v[0][2] for _, v in lift])
    if result.picks[0].outcome == "success":
        assert z.max() - z[0] > 0.10


def test_the_layout_and_the_per_object_summary(episode):
    path, rec, _, result = episode
    assert sorted(rec.views) == sorted(VIEW_NAMES)
    assert "/plots/gripper_opening" in rec.entities
    assert not any(e.startswith("/plots/pose_error") for e in rec.entities)  # in the summary
    (pick,) = rec.summary["picks"]
    assert pick["score"] is not None and pick["confident"] in (True, False)
    assert TARGET in summary_markdown(rec.summary)


def test_verified_hypotheses_and_estimates_are_drawn(episode):
    path, rec, names, _ = episode
    for name in names:
        assert f"/world/estimates/{name}" in rec.entities
        labels = component(path, f"/world/hypotheses/{name}/chosen", "Boxes3D:labels")
        assert labels and labels[0][1][0][0].replace(".", "").split(",")[0].isdigit()


def _depth_to_world(path, image: str, pose_entity: str, flip: bool):
    """3000 of an image's depth pixels through its logged pinhole, in the world frame by its
    camera entity's logged pose at the image's time (`flip`: the entity has MuJoCo's camera
    axes, y up and z back, not OpenCV's); and that time."""
    ((t, fmt),) = component(path, f"{image}/depth", "DepthImage:format")[:1]
    ((_, buf),) = component(path, f"{image}/depth", "DepthImage:buffer")[:1]
    w, h = fmt[0]["width"], fmt[0]["height"]
    depth = np.frombuffer(np.asarray(buf[0], np.uint8).tobytes(), np.float32).reshape(h, w)
    ((_, K),) = component(path, image, "Pinhole:image_from_camera")[:1]
    K = _mat(K[0])
    c2w = _pose(path, pose_entity, t["step"])
    v, u = np.nonzero(depth > 0)
    pick = np.random.default_rng(0).choice(len(v), 3000, replace=False)
    v, u = v[pick], u[pick]
    z = depth[v, u]
    cam = np.stack([(u + 0.5 - K[0, 2]) * z / K[0, 0], (v + 0.5 - K[1, 2]) * z / K[1, 1], z], 1)
    if flip:
        cam = cam * [1.0, -1.0, -1.0]
    return cam @ c2w[:3, :3].T + c2w[:3, 3], t


def _distance_to_logged_meshes(path, rec, world, t):
    parts = []
    for entity in rec.meshes:
        mesh = _static_mesh(path, entity)
        parent = entity.rsplit("/", 1)[0]
        if entity == "/world/floor":
            pose = np.eye(4)
        elif entity.startswith("/world/table/"):
            pose = _pose(path, "/world/table")
        else:  # objects and robot links: their pose at the time of the image
            pose = _pose(path, parent, t["step"])
        mesh.apply_transform(pose)
        parts.append(mesh)
    scene = trimesh.util.concatenate(parts)
    return trimesh.proximity.closest_point(scene, world)[1]


def test_the_depth_lands_on_the_logged_meshes(episode):
    """Depth (metres) through the logged pinhole and camera pose lands on the logged table,
    floor, objects and robot at the time it was logged, within a centimetre."""
    path, rec, names, _ = episode
    world, t = _depth_to_world(path, "/world/camera/image", "/world/camera", flip=False)
    distance = _distance_to_logged_meshes(path, rec, world, t)
    assert np.median(distance) < 0.003, np.median(distance)
    assert np.percentile(distance, 99) < 0.01, np.percentile(distance, 99)


def test_the_hand_cameras_depth_lands_on_the_logged_meshes(episode):
    """The same for the hand camera: its pinhole hangs from its body, logged with the robot."""
    path, rec, names, _ = episode
    body = f"/world/robot/{robot_names.HAND_CAMERA_BODY}"
    assert any(m.startswith(f"{body}/") for m in rec.meshes)  # its housing
    world, t = _depth_to_world(path, f"{body}/image", body, flip=True)
    distance = _distance_to_logged_meshes(path, rec, world, t)
    assert np.median(distance) < 0.003, np.median(distance)
    assert np.percentile(distance, 99) < 0.01, np.percentile(distance, 99)


def test_a_large_mesh_is_drawn_by_its_sharpest_edges():
    box = trimesh.creation.box(extents=[0.1, 0.2, 0.3])
    for _ in range(4):
        box = box.subdivide()  # 4608 edges, 192 of them on the box's 12 creases
    model = type("M", (), {"vertices": box.vertices, "faces": box.faces})()
    edges = wireframe(model)
    assert edges.shape[1:] == (2, 3) and len(edges) == 12 * 16  # the creases, nothing flat
    # every crease edge is kept: both its ends lie on the same two faces of the box
    on_face = np.isclose(edges, [0.05, 0.1, 0.15], atol=1e-9).astype(int)
    on_face -= np.isclose(edges, [-0.05, -0.1, -0.15], atol=1e-9)  # +1 / -1: which face
    same = (on_face[:, 0] == on_face[:, 1]) & (on_face[:, 0] != 0)
    assert (same.sum(axis=1) == 2).sum() == 12 * 16


@pytest.mark.slow
def test_a_screenshot_of_the_recording_in_its_layout(episode, tmp_path):
    from grasp_demo.screenshot import available, screenshot

    if not available():
        pytest.skip("needs xvfb and mesa-vulkan-drivers (Debian) to render the viewer")
    import cv2

    out = screenshot(episode[0], tmp_path / "shot.png", size="800x500")
    image = cv2.imread(str(out))
    assert image.shape[:2] == (1000, 1600)  # the viewer draws at scale 2
    assert image.std() > 20  # panels with content, not one colour
    with pytest.raises(FileExistsError):
        screenshot(episode[0], out)
