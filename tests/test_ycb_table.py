import cv2
import mujoco
import numpy as np
import pytest
import trimesh

from scenes import Randomization, SceneError, build_scene
from scenes.ycb_table import REACH, TABLE_TOP


@pytest.fixture(scope="module")
def scene():
    with build_scene("ycb_table", seed=3, n_objects=6) as s:
        yield s


@pytest.fixture(scope="module")
def frame(scene):
    return scene.render(amodal=True)


def _world_points(frame, mask):
    pts = frame.intrinsics.backproject(frame.depth)[mask]
    c2w = frame.camera_to_world
    return pts @ c2w[:3, :3].T + c2w[:3, 3]


def test_compiled_meshes_sit_where_the_model_file_put_them(scene):
    """MuJoCo re-centred each mesh; the body pose still maps model vertices onto it."""
    m, d = scene.model, scene.data
    for o in scene.objects:
        geom = m.geom(o.names.visual_geom)
        mesh_id = int(geom.dataid[0])
        start, count = m.mesh_vertadr[mesh_id], m.mesh_vertnum[mesh_id]
        compiled = m.mesh_vert[start : start + count].astype(np.float64)
        gx = d.geom(geom.id)
        world = compiled @ gx.xmat.reshape(3, 3).T + gx.xpos
        pose = scene.object_pose(o.name)
        expected = o.model.vertices @ pose[:3, :3].T + pose[:3, 3]
        assert np.abs(world - expected).max() < 1e-6  # float32 mesh storage


@pytest.mark.slow
def test_rendered_depth_lies_on_the_posed_model_surfaces(scene, frame):
    kernel = np.ones((5, 5), np.uint8)  # skip the pixels that straddle an edge
    for gt in frame.objects:
        mask = cv2.erode(gt.mask_visible.astype(np.uint8), kernel).astype(bool)
        if mask.sum() < 20:
            continue
        pw = _world_points(frame, mask)
        m2w = gt.model_to_world
        pm = (pw - m2w[:3, 3]) @ m2w[:3, :3]
        model = scene.object(gt.name).model
        mesh = trimesh.Trimesh(model.vertices, model.faces, process=False)
        _, dist, _ = trimesh.proximity.closest_point_naive(mesh, pm[:: max(1, len(pm) // 2000)])
        assert dist.max() < 1e-3, gt.name


def test_table_pixels_back_project_onto_the_table_top(frame):
    near_objects = cv2.dilate((frame.segmentation > 0).astype(np.uint8), np.ones((9, 9), np.uint8))
    pw = _world_points(frame, (frame.depth > 0) & (near_objects == 0))
    on_table = (pw[:, 0] > 0.15) & (pw[:, 0] < 0.95) & (np.abs(pw[:, 1]) < 0.55)
    assert on_table.sum() > 50_000
    assert np.abs(pw[on_table, 2] - TABLE_TOP).max() < 1e-3


def test_images_are_consistent(frame):
    h, w = frame.intrinsics.height, frame.intrinsics.width
    assert frame.rgb.shape == (h, w, 3) and frame.rgb.dtype == np.uint8
    assert frame.depth.shape == (h, w) and frame.depth.dtype == np.float32
    assert frame.segmentation.shape == (h, w)
    ids = {o.obj_id for o in frame.objects}
    assert set(np.unique(frame.segmentation)) <= ids | {0}
    assert np.all(frame.depth[frame.segmentation > 0] > 0)


def test_ground_truth_poses_and_masks(frame):
    w2c = np.linalg.inv(frame.camera_to_world)
    for gt in frame.objects:
        assert gt.model_to_camera == pytest.approx(w2c @ gt.model_to_world)
        assert 0.75 < np.linalg.norm(gt.model_to_camera[:3, 3]) < 1.25
        assert gt.px_count_visible == gt.mask_visible.sum()
        assert 0.0 <= gt.visib_fract <= 1.0
        assert gt.px_count_all >= gt.px_count_visible
        if gt.px_count_visible:
            x, y, bw, bh = gt.bbox_visible
            ys, xs = np.nonzero(gt.mask_visible)
            assert (xs.min(), ys.min(), xs.max() + 1, ys.max() + 1) == (x, y, x + bw, y + bh)


@pytest.mark.parametrize("seed", [0, 1, 2, 7])
def test_settled_scene_is_valid(seed):
    with build_scene("ycb_table", seed=seed, n_objects=5) as s:
        m, d = s.model, s.data
        object_bodies = {m.body(o.names.body).id for o in s.objects}
        for c in d.contact[: d.ncon]:
            if {int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])} & object_bodies:
                assert c.dist > -3e-3
        w2c = np.linalg.inv(s.camera_pose())
        for o in s.objects:
            pose = s.object_pose(o.name)
            assert REACH[0] <= np.hypot(*pose[:2, 3]) <= REACH[1]
            pts = o.model.points @ pose[:3, :3].T + pose[:3, 3]
            assert pts[:, 2].min() > TABLE_TOP - 3e-3
            uv = s.intrinsics.project(pts @ w2c[:3, :3].T + w2c[:3, 3])
            assert uv.min() >= 0 and uv[:, 0].max() <= 639 and uv[:, 1].max() <= 479
            dof = m.jnt_dofadr[m.joint(o.names.joint).id]
            assert np.abs(d.qvel[dof : dof + 6]).max() < 0.05


def test_same_seed_same_scene_bit_for_bit():
    with (
        build_scene("ycb_table", seed=11, n_objects=4) as a,
        build_scene("ycb_table", seed=11, n_objects=4) as b,
    ):
        assert [o.name for o in a.objects] == [o.name for o in b.objects]
        assert np.array_equal(a.data.qpos, b.data.qpos)
        fa, fb = a.render(), b.render()
        assert np.array_equal(fa.rgb, fb.rgb)
        assert np.array_equal(fa.depth, fb.depth)
        assert np.array_equal(fa.segmentation, fb.segmentation)


def test_other_seed_other_scene():
    with (
        build_scene("ycb_table", seed=11, n_objects=4) as a,
        build_scene("ycb_table", seed=12, n_objects=4) as b,
    ):
        assert not np.array_equal(a.data.qpos[-7 * 4 :], b.data.qpos[-7 * 4 :])


def test_chosen_objects_are_used():
    names = ("025_mug", "024_bowl", "003_cracker_box")
    with build_scene("ycb_table", seed=0, objects=names) as s:
        assert sorted(o.name for o in s.objects) == sorted(names)


@pytest.mark.slow
def test_randomization_changes_the_look_and_is_seeded():
    rand = Randomization(lighting=True, table=True, camera_jitter=0.03, object_count=(2, 4))
    with (
        build_scene("ycb_table", seed=5, randomization=rand) as a,
        build_scene("ycb_table", seed=5, randomization=rand) as b,
        build_scene("ycb_table", seed=6, randomization=rand) as c,
    ):
        assert np.array_equal(a.render().rgb, b.render().rgb)
        assert 2 <= len(a.objects) <= 4 and 2 <= len(c.objects) <= 4
        assert np.linalg.norm(a.camera_pose()[:3, 3] - c.camera_pose()[:3, 3]) > 1e-3
        assert np.abs(a.render().rgb.astype(int) - c.render().rgb.astype(int)).mean() > 5


def test_menagerie_robot_scene(menagerie_root):
    with build_scene("ycb_table", seed=3, n_objects=3, robot="menagerie") as s:
        assert s.model.body("hand") and s.model.actuator("actuator8")
        assert s.render().segmentation.max() > 0


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"name": "kitchen"}, "unknown scene"),
        ({"objects": ("025_mug", "999_teapot")}, "unknown object"),
        ({"robot": "ur5e"}, "unknown robot"),
        ({"n_objects": 22}, "at most one of each"),
        ({"n_objects": 21}, "do not fit"),
        ({"objects": ("025_mug", "025_mug")}, "at most once"),
        ({"lights": 3}, "no option"),
    ],
)
def test_bad_input_is_named(kwargs, message):
    kwargs = {"name": "ycb_table", **kwargs}
    with pytest.raises(SceneError, match=message):
        build_scene(**kwargs)


def test_models_folder_with_a_missing_file(tmp_path):
    from scenes.objects.procedural import build_object
    from scenes.objects.ycb_layout import write_models

    write_models([build_object("025_mug"), build_object("024_bowl")], tmp_path)
    (tmp_path / "models/024_bowl/textured.obj").unlink()
    (tmp_path / "models/025_mug/texture_map.png").unlink()
    with pytest.raises(SceneError, match="texture_map.png"):
        build_scene("ycb_table", seed=0, models=tmp_path, n_objects=1)


def test_upright_placement_stands_objects_on_their_base():
    from scenes import build_scene

    upright = ("007_tuna_fish_can", "004_sugar_box", "006_mustard_bottle")
    scene = build_scene("ycb_table", seed=4, objects=upright, placement="upright")
    yaws = []
    for name in upright:
        R = scene.object_pose(name)[:3, :3]
        assert R[2, 2] > np.cos(np.radians(10)), name  # its model's z axis still points up
        yaws.append(np.arctan2(R[1, 0], R[0, 0]))
    assert np.ptp(yaws) > np.radians(5)  # a random yaw each, not one orientation


def test_an_unknown_placement_is_named():
    from scenes import SceneError, build_scene

    with pytest.raises(
        SceneError, match="unknown placement 'stacked'; choose one of drop, upright, pile, packed"
    ):
        build_scene("ycb_table", seed=0, placement="stacked")


def test_objects_at_rest_fall_asleep_after_the_settle_and_the_arm_never_does():
    with (
        build_scene("ycb_table", seed=11, n_objects=4) as a,
        build_scene("ycb_table", seed=11, n_objects=4, sleep=False) as b,
    ):
        # the settled scene, so every rendered data set, is the same with or without sleep
        assert np.array_equal(a.data.qpos, b.data.qpos)
        assert np.array_equal(a.render().rgb, b.render().rgb)
        for s in (a, b):
            for _ in range(500):  # one simulated second at rest
                mujoco.mj_step(s.model, s.data)
        m = a.model
        sleeping = [o for o in a.objects if _asleep(a, o)]
        assert sleeping  # (an object still creeping at 1 mm/s or more stays awake)
        for o in sleeping:
            dof = m.jnt_dofadr[m.joint(o.names.joint).id]
            assert not a.data.qvel[dof : dof + 6].any()
        assert not any(_asleep(b, o) for o in b.objects)
        arm = m.body_treeid[m.body("link1").id]
        assert a.data.tree_asleep[arm] < 0 and b.data.tree_asleep[arm] < 0
        _assert_where_the_awake_world_leaves_them(a, b)


@pytest.mark.slow
def test_a_settled_heap_falls_asleep_where_the_awake_world_leaves_it():
    # At 1e-4 m/s one object of this heap in ten slept after a second; its contacts keep the
    # others trembling above that, so every pick's physics simulated the whole heap.
    with (
        build_scene("ycb_table", seed=5, placement="pile") as a,
        build_scene("ycb_table", seed=5, placement="pile", sleep=False) as b,
    ):
        for s in (a, b):
            mujoco.mj_step(s.model, s.data, nstep=500)  # one simulated second at rest
        assert all(_asleep(a, o) for o in a.objects)
        _assert_where_the_awake_world_leaves_them(a, b)


def _asleep(scene, obj) -> bool:
    m = scene.model
    return bool(scene.data.tree_asleep[m.body_treeid[m.body(obj.names.body).id]] >= 0)


def _assert_where_the_awake_world_leaves_them(sleeping, awake) -> None:
    for o in sleeping.objects:
        pa, pb = (s.data.body(o.names.body).xpos for s in (sleeping, awake))
        assert np.linalg.norm(pa - pb) < 1e-3
