import json
from dataclasses import replace

import numpy as np
import pytest
import torch
from scipy.spatial import cKDTree

from perception.data.crops import CropConfig
from perception.data.pose_dataset import EVALUATION, PoseDataset
from perception.data.views import ViewsConfig, ViewsMismatch, chunk_folders, generate_views
from scenes import ObjectSet
from scenes.views import ViewConfig, ViewSampler


@pytest.fixture(scope="module")
def sampler():
    with ViewSampler(ObjectSet.load(None), seed=3) as s:
        yield s


def test_a_view_shows_the_drawn_objects_where_their_poses_say(sampler):
    frame = sampler.render(np.random.default_rng(0))
    lo, hi = ViewConfig().objects_per_view
    assert lo <= len(frame.objects) <= hi
    seen = set(np.unique(frame.segmentation)) - {0}
    assert seen <= {o.obj_id for o in frame.objects}  # the parked objects stay out of sight
    pts = frame.intrinsics.backproject(frame.depth)
    for o in frame.objects:
        if o.px_count_visible < 200:
            continue
        model = sampler.scene.object(o.name).model
        T = o.model_to_camera
        in_model = (pts[o.mask_visible] - T[:3, 3]) @ T[:3, :3]
        dist, _ = cKDTree(model.points).query(in_model)
        assert np.median(dist) < 0.004, o.name


def test_views_are_seeded(sampler):
    a = sampler.render(np.random.default_rng(7))
    sampler.render(np.random.default_rng(8))
    b = sampler.render(np.random.default_rng(7))
    assert np.array_equal(a.rgb, b.rgb) and [o.name for o in a.objects] == [
        o.name for o in b.objects
    ]


def test_views_split_is_written_by_chunks_resumed_and_read(tmp_path):
    cfg = ViewsConfig(tmp_path, views=4, seed=1, views_per_chunk=2, workers=1, progress=False)
    first = generate_views(cfg)
    assert first["rendered_now"] == 2 and first["instances"] > 4
    folders = chunk_folders(tmp_path / "views")
    stamp = [(f / "rgb.npy").stat().st_mtime_ns for f in folders]
    again = generate_views(cfg)
    assert again["rendered_now"] == 0
    assert [(f / "rgb.npy").stat().st_mtime_ns for f in folders] == stamp
    with pytest.raises(ViewsMismatch, match="another --split"):
        generate_views(ViewsConfig(tmp_path, views=4, seed=2, views_per_chunk=2, workers=1))
    assert json.loads((tmp_path / "views" / "views.json").read_text())["seed"] == 1

    ds = PoseDataset(tmp_path, "views", list(range(1, 22)), EVALUATION, progress=False)
    assert len(ds) == first["instances"]
    for i in range(0, len(ds), 3):
        s = ds[i]
        R, t = s["R"].numpy(), s["t"].numpy()
        assert np.abs(s["canonical"].numpy() @ R.T + t - s["points"].numpy()).max() < 1e-5
        dist, _ = cKDTree(ds.models[int(s["obj_id"])].points).query(s["canonical"].numpy())
        assert np.median(dist) < 0.004
    # Read at another crop size, the crops are resized and their pixel indices move with them.
    small = PoseDataset(
        tmp_path, "views", list(range(1, 22)), replace(EVALUATION, crop=CropConfig(crop=48))
    )
    a, b = ds[0], small[0]
    assert b["rgb"].shape == (3, 48, 48) and torch.equal(a["points"], b["points"])
    rows, cols = a["choose"] // 96, a["choose"] % 96
    assert torch.equal(b["choose"], (rows * 48 // 96) * 48 + cols * 48 // 96)
    with pytest.raises(ValueError, match="rendered views"):
        PoseDataset(tmp_path, "views", [1], EVALUATION, depth_noise=True, progress=False)


def test_objects_rest_in_one_of_their_stable_poses(sampler):
    from scenes.views import RestingPoses

    frame = sampler.render(np.random.default_rng(11))
    for o in frame.objects:
        up_in_model = o.model_to_world[:3, :3].T @ np.array([0.0, 0.0, 1.0])
        stable = RestingPoses.of(sampler.scene.object(o.name).model)
        ups = np.einsum("kji,j->ki", stable.rotations, [0.0, 0.0, 1.0])  # R_k^T e_z
        assert np.min(np.linalg.norm(ups - up_in_model, axis=1)) < 1e-6, o.name


def test_an_unknown_view_placement_is_refused():
    from scenes import SceneError

    with pytest.raises(SceneError, match="placement 'flying'"):
        ViewConfig(placement="flying")
