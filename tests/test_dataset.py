from dataclasses import replace

import numpy as np
import torch

from perception.data.crops import CropCache
from perception.data.pose_dataset import (
    EVALUATION,
    Augmentation,
    PoseDataset,
    SampleConfig,
    remix_colours,
)


def test_samples_are_consistent_with_their_ground_truth(tiny_bop):
    ds = PoseDataset(tiny_bop, "train", list(range(1, 22)), EVALUATION, progress=False)
    assert len(ds) > 20
    for i in range(0, len(ds), 5):
        s = ds[i]
        R, t = s["R"].numpy(), s["t"].numpy()
        # The DCM target moved by the true pose gives back the observed points.
        assert np.abs(s["canonical"].numpy() @ R.T + t - s["points"].numpy()).max() < 1e-5
        assert np.allclose(s["target"].numpy(), s["model_points"].numpy() @ R.T + t, atol=1e-6)
        assert s["choose"].min() >= 0 and s["choose"].max() < 96 * 96
        assert s["rgb"].shape == (3, 96, 96)
        model = ds.models[int(s["obj_id"])]
        assert bool(s["symmetric"]) == model.symmetric


def test_augmentation_is_seeded_and_changes_the_sample(tiny_bop):
    seeded = SampleConfig(seed=3)
    a = PoseDataset(tiny_bop, "train", list(range(1, 22)), seeded, progress=False)
    b = PoseDataset(tiny_bop, "train", list(range(1, 22)), seeded, progress=False)
    plain = PoseDataset(
        tiny_bop, "train", list(range(1, 22)), replace(EVALUATION, seed=3), progress=False
    )
    for key in ("rgb", "points", "t"):
        assert torch.equal(a[4][key], b[4][key])
    assert not torch.equal(a[4]["points"], plain[4]["points"])
    a.set_epoch(1)
    assert not torch.equal(a[4]["points"], b[4]["points"])


def test_cache_is_built_once_and_limits_objects(tiny_bop, tmp_path):
    ds = PoseDataset(tiny_bop, "train", [2, 3, 4], cache_root=tmp_path, progress=False)
    assert set(int(ds[i]["obj_id"]) for i in range(len(ds))) <= {2, 3, 4}
    assert [int(ds[i]["obj"]) for i in range(len(ds))] == [
        [2, 3, 4].index(int(ds[i]["obj_id"])) for i in range(len(ds))
    ]
    (folder,) = list(tmp_path.iterdir())
    built = (folder / "rgb.npy").stat().st_mtime_ns
    # Another data set over the same split and crops reads the same cache, not a new one.
    other = PoseDataset(tiny_bop, "train", [5, 6], cache_root=tmp_path, progress=False)
    assert other.cache.folder == folder and list(tmp_path.iterdir()) == [folder]
    assert (folder / "rgb.npy").stat().st_mtime_ns == built
    assert CropCache(folder).meta["instances"] >= len(ds) + len(other)


def test_depth_noise_moves_the_points_a_little_and_has_its_own_cache(tiny_bop):
    kw = dict(sample=EVALUATION, progress=False)
    clean = PoseDataset(tiny_bop, "val", list(range(1, 22)), **kw)
    noisy = PoseDataset(tiny_bop, "val", list(range(1, 22)), depth_noise=True, **kw)
    again = PoseDataset(tiny_bop, "val", list(range(1, 22)), depth_noise=True, **kw)
    assert noisy.cache.folder != clean.cache.folder
    assert len(noisy) > 0
    assert torch.equal(noisy[0]["points"], again[0]["points"])  # seeded by the image
    # Same instance, same pose; the noisy cloud differs but stays on the object (~mm-cm).
    assert torch.equal(noisy[0]["t"], clean[0]["t"])
    c, n = clean[0]["points"].numpy(), noisy[0]["points"].numpy()
    assert not np.allclose(c, n)
    assert abs(np.median(c[:, 2]) - np.median(n[:, 2])) < 0.01


def test_remixed_colours_keep_the_crops_edges_and_change_its_hues():
    rng = np.random.default_rng(0)
    crop = np.zeros((8, 8, 3), np.float32)
    crop[:, 4:] = (0.9, 0.2, 0.1)  # a red half beside a black one
    remixed = [remix_colours(crop, np.random.default_rng(s)) for s in range(40)]
    for out in remixed:
        assert out.shape == crop.shape and out.min() >= 0 and out.max() <= 1
        assert np.all(out[:, :4] == 0)  # black stays black: the edge is where it was
        assert np.ptp(out[:, 4:].reshape(-1, 3), axis=0).max() < 1e-6  # one colour still
    colours = np.array([out[0, 7] for out in remixed])
    assert np.any(colours[:, 1] > colours[:, 0])  # some red halves are no longer red
    assert np.any(np.ptp(colours, axis=1) < 1e-6)  # and some are grey
    np.testing.assert_array_equal(
        remix_colours(crop, rng), remix_colours(crop, np.random.default_rng(0))
    )


def test_colourless_samples_keep_their_geometry_and_lose_every_colour(tiny_bop):
    plain = replace(EVALUATION, augmentation=Augmentation.none())
    blank = replace(plain, augmentation=replace(Augmentation.none(), colourless=1.0))
    ids = list(range(1, 22))
    a = PoseDataset(tiny_bop, "train", ids, plain, progress=False)
    b = PoseDataset(tiny_bop, "train", ids, blank, progress=False)
    for i in range(3):
        rgb = b[i]["rgb"].reshape(3, -1)
        assert torch.all(rgb.max(dim=1).values == rgb.min(dim=1).values)  # one colour
        for key in ("points", "choose", "target", "R", "t"):
            assert torch.equal(a[i][key], b[i][key]), key
    assert not torch.equal(b[0]["rgb"][:, 0, 0], b[1]["rgb"][:, 0, 0])  # not the same colour


def test_appearance_augmentation_remixes_some_samples_colours_only(tiny_bop):
    plain = replace(EVALUATION, augmentation=Augmentation.none())
    remix = replace(plain, augmentation=replace(Augmentation.none(), appearance=1.0))
    ids = list(range(1, 22))
    a = PoseDataset(tiny_bop, "train", ids, plain, progress=False)[0]
    b = PoseDataset(tiny_bop, "train", ids, remix, progress=False)[0]
    assert not torch.equal(a["rgb"], b["rgb"])
    for key in ("points", "choose", "target", "R", "t"):
        assert torch.equal(a[key], b[key]), key
