import numpy as np
import pytest
import torch

from perception.nn.segnet import SegNet, SegNetConfig
from perception.segmentation.mask_source import LearnedMasks
from perception.segmentation.postprocess import instances
from perception.segmentation.train import main as train_main
from perception.segmentation.training import iou_from_confusion


def _probs(labels: np.ndarray, n: int) -> np.ndarray:
    p = np.full((n, *labels.shape), 0.01)
    for c in range(n):
        p[c][labels == c] = 0.9
    return p / p.sum(0)


def test_postprocessing_keeps_one_component_per_class_and_drops_specks():
    labels = np.zeros((100, 100), int)
    labels[10:40, 10:40] = 1  # 900 px
    labels[60:64, 60:64] = 1  # a stray 16 px blob of the same class
    labels[70:75, 10:15] = 2  # 25 px: too small to be an object
    det = instances(_probs(labels, 3), class_ids=[5, 9], min_pixels=100)
    assert list(det.found) == [5]
    assert det.found[5].pixels == 900 and not det.found[5].mask[61, 61]
    assert det.too_small == {9: 25}
    assert 0.8 < det.found[5].confidence <= 1.0


def test_a_class_map_beyond_the_given_classes_is_refused():
    from perception.segmentation.postprocess import instances_from_labels

    labels = np.zeros((10, 10), np.uint8)
    labels[2:5, 2:5] = 3
    with pytest.raises(ValueError, match="class ids"):
        instances_from_labels(labels, np.ones((10, 10)), [1, 2], min_pixels=1)


def test_an_empty_image_gives_no_detections():
    det = instances(_probs(np.zeros((50, 50), int), 4), class_ids=[1, 2, 3])
    assert det.found == {} and det.too_small == {}


def test_iou_from_a_confusion_matrix():
    conf = np.array([[8, 2], [1, 4]])  # rows: truth, columns: prediction
    iou = iou_from_confusion(conf)
    assert iou[1] == pytest.approx(4 / (4 + 2 + 1))
    assert iou[0] == pytest.approx(8 / (8 + 1 + 2))


def test_network_shapes():
    net = SegNet(SegNetConfig(n_classes=22)).eval()
    with torch.no_grad():
        assert net(torch.randn(1, 3, 240, 320)).shape == (1, 22, 240, 320)
        rgbd = SegNet(SegNetConfig(n_classes=22, depth=True)).eval()
        assert rgbd(torch.randn(1, 4, 240, 320)).shape == (1, 22, 240, 320)
        assert rgbd(torch.randn(1, 4, 50, 70)).shape == (1, 22, 50, 70)  # not a multiple of 16


def test_a_checkpoint_with_a_removed_experimental_head_is_refused():
    with pytest.raises(ValueError, match="fine_head"):
        SegNetConfig.from_dict({"n_classes": 22, "fine_head": True})
    # Shipped checkpoints hold the fields switched off: those read as before.
    cfg = SegNetConfig.from_dict({"n_classes": 22, "fine_head": False, "subpixel_head": False})
    assert cfg == SegNetConfig(n_classes=22, centred=False)


def test_a_depth_network_gives_masks_at_camera_size():
    net = SegNet(SegNetConfig(n_classes=22, depth=True)).eval()
    seg = LearnedMasks(net, [{"id": i, "name": str(i)} for i in range(1, 22)], torch.device("cpu"))
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (480, 640, 3), dtype=np.uint8)
    labels, confidence = seg.classify(rgb, np.full((480, 640), 1.0, np.float32))
    assert labels.shape == (480, 640) and labels.max() < 22
    assert np.isfinite(confidence).all()


def test_a_checkpoint_config_from_before_depth_builds_a_colour_only_network():
    cfg = SegNetConfig.from_dict({"n_classes": 22, "widths": [24, 48, 96, 160], "input_scale": 0.5})
    assert cfg == SegNetConfig(n_classes=22, centred=False) and not cfg.depth


def test_the_depth_channel_is_the_scaled_depth_image(tiny_bop):
    from perception.data.bop import BopSplit
    from perception.segmentation.data import DEPTH_OFFSET_M, DEPTH_RANGE_M, SegmentationData

    ds = SegmentationData(
        tiny_bop, "val", list(range(1, 22)), 0.5, False, depth=True, progress=False
    )
    x, y = ds[0]
    assert x.shape == (4, *y.shape)
    split = BopSplit(tiny_bop, "val")
    full = split.depth(*split.images[0])
    blocks = full.reshape(full.shape[0] // 2, 2, full.shape[1] // 2, 2)
    whole = (blocks > 0).all(axis=(1, 3))  # footprints with all four depths valid
    metres = x[3].numpy()[whole] * DEPTH_RANGE_M + DEPTH_OFFSET_M
    mean = blocks.mean(axis=(1, 3))[whole]  # the footprint's mean, centred like the colour
    np.testing.assert_allclose(metres, mean, rtol=1e-3)  # cached as float16


@pytest.fixture(scope="module")
def tiny_seg(tiny_bop, tmp_path_factory):
    out = tmp_path_factory.mktemp("seg")
    assert (
        train_main(
            [
                "--data",
                str(tiny_bop),
                "--out",
                str(out),
                # 150 steps gave a lift of 1.45 on an AMD EPYC, above 1.5 on a Xeon: a short
                # training's path differs between CPUs. 400 gave 1.8 on the EPYC.
                "--steps",
                "400",
                "--batch",
                "4",
                "--eval-every",
                "400",
                "--crop",  # object-centred windows: 60 steps on whole frames learn nothing
                "120",
                "160",
                "--quiet",
                "--lr",
                "5e-3",
            ]
        )
        == 0
    )
    return out / "best.pt"


@pytest.mark.slow
def test_a_short_training_beats_chance(tiny_bop, tiny_seg):
    from perception.data.bop import BopSplit
    from perception.segmentation.data import label_map

    seg = LearnedMasks.from_checkpoint(tiny_seg)
    split = BopSplit(tiny_bop, "val")
    class_of = {i: k + 1 for k, i in enumerate(seg.class_ids)}
    found = total_object = called_object = total = 0
    assert seg.needs_depth  # the training default
    for sid, iid in split.images:
        pred = seg.probabilities(split.rgb(sid, iid), split.depth(sid, iid)).argmax(0)
        truth = label_map(split, sid, iid, class_of, pred.shape)
        fg = truth > 0
        found += ((pred > 0) & fg).sum()
        total_object += fg.sum()
        called_object += (pred > 0).sum()
        total += pred.size
    recall = found / total_object
    # Calling pixels "object" at random finds object pixels at the rate it calls them (a lift
    # of 1; over ~10^6 pixels its spread is far below 0.5).
    lift = recall / (called_object / total)
    called, present = called_object / total, total_object / total
    assert recall > 0.3 and lift > 1.5, (recall, lift, called, present)


@pytest.mark.slow
def test_a_depth_reading_network_refuses_missing_or_millimetre_depth(tiny_bop, tiny_seg):
    from perception.data.bop import BopSplit

    seg = LearnedMasks.from_checkpoint(tiny_seg)
    split = BopSplit(tiny_bop, "val")
    rgb, depth = split.rgb(*split.images[0]), split.depth(*split.images[0])
    with pytest.raises(ValueError, match="depth"):
        seg.detect(rgb)
    with pytest.raises(ValueError, match="millimetres"):
        seg.detect(rgb, depth * 1000.0)
    with pytest.raises(ValueError, match="differ in size"):
        seg.detect(rgb, depth[::2, ::2])


@pytest.mark.slow
def test_pose_samples_from_learned_masks(tiny_bop, tiny_seg, tmp_path, monkeypatch):
    from perception.data.pose_dataset import EVALUATION, PoseDataset
    from perception.nn import checkpoint

    ids = list(range(1, 22))

    def samples(cache_root, segmentation=None):
        masks = LearnedMasks.from_checkpoint(segmentation) if segmentation else None
        return PoseDataset(
            tiny_bop, "val", ids, EVALUATION, masks=masks, cache_root=cache_root, progress=False
        )

    oracle = samples(tmp_path)
    learned = samples(tmp_path, segmentation=tiny_seg)
    assert len(learned) <= len(oracle)
    assert len(list(tmp_path.iterdir())) == 2  # one cache per mask source
    # Other segmentation weights must not reuse the first weights' masks.
    ckpt = checkpoint.load(tiny_seg)
    ckpt["model"]["head.bias"] = ckpt["model"]["head.bias"] + 0.1
    other = tmp_path / "other_weights" / "seg.pt"
    checkpoint.save(other, {k: v for k, v in ckpt.items() if k != "format"})
    samples(tmp_path / "caches", segmentation=other)
    samples(tmp_path / "caches", segmentation=tiny_seg)
    assert len(list((tmp_path / "caches").iterdir())) == 2
    # Nor the same weights read another way (a new mask pipeline).
    import perception.segmentation.mask_source as mask_source

    monkeypatch.setattr(mask_source, "MASK_PIPELINE", mask_source.MASK_PIPELINE + 1)
    samples(tmp_path / "caches", segmentation=tiny_seg)
    assert len(list((tmp_path / "caches").iterdir())) == 3


def test_the_loss_rewards_finding_small_objects():
    from perception.segmentation.training import segmentation_loss

    target = torch.zeros(1, 40, 40, dtype=torch.long)
    target[0, 10:14, 10:14] = 3  # 1% of the image
    right = torch.full((1, 5, 40, 40), -5.0)
    right[:, 0] = 5.0
    right[0, :, 10:14, 10:14] = -5.0
    right[0, 3, 10:14, 10:14] = 5.0
    all_background = torch.full((1, 5, 40, 40), -5.0)
    all_background[:, 0] = 5.0
    assert segmentation_loss(right, target) < 0.1
    # Calling everything background costs far more than its 1% of pixels would suggest.
    assert segmentation_loss(all_background, target) > 1.0


@pytest.mark.slow
def test_evaluation_reports_the_class_map_and_the_estimators_masks(tiny_bop, tiny_seg):
    from perception.data.bop import BopSplit
    from perception.segmentation.data import label_map
    from perception.segmentation.evaluation import SegEvalConfig, evaluate, markdown

    r = evaluate(SegEvalConfig(tiny_bop, "val", tiny_seg, pose_check=1, progress=False))
    # The reported IoU is the pixel IoU of the class maps, counted here independently.
    seg = LearnedMasks.from_checkpoint(tiny_seg)
    split = BopSplit(tiny_bop, "val")
    class_of = {i: k + 1 for k, i in enumerate(seg.class_ids)}
    inter, union = np.zeros(len(class_of) + 1), np.zeros(len(class_of) + 1)
    for sid, iid in split.images:
        pred = seg.classify(split.rgb(sid, iid), split.depth(sid, iid))[0]
        truth = label_map(split, sid, iid, class_of, pred.shape)
        for c in range(1, len(inter)):
            inter[c] += ((pred == c) & (truth == c)).sum()
            union[c] += ((pred == c) | (truth == c)).sum()
    seen = union[1:] > 0
    assert r["miou"] == pytest.approx((inter[1:][seen] / union[1:][seen]).mean(), abs=1e-9)
    assert r["masks"]["per_class_iou"].keys() == r["per_class_iou"].keys()
    assert r["pose_under_2cm"]["instances"] > 0
    assert "masks: IoU" in markdown(r, "tiny")


def test_the_loss_equals_its_one_hot_definition():
    from perception.segmentation.training import segmentation_loss

    torch.manual_seed(0)
    logits = (3 * torch.randn(2, 6, 12, 16)).requires_grad_()
    target = torch.randint(0, 6, (2, 12, 16))
    target[:, :4] = 0
    target[target == 4] = 5  # one class absent: it must not enter the Dice mean
    weight = torch.tensor([0.25, 1, 1, 1, 1, 1])
    ce = torch.nn.functional.cross_entropy(logits, target, weight=weight)
    prob = torch.softmax(logits, 1)
    onehot = torch.nn.functional.one_hot(target, 6).permute(0, 3, 1, 2).float()
    inter, total = (prob * onehot).sum((0, 2, 3)), (prob + onehot).sum((0, 2, 3))
    present = torch.tensor([False, True, True, True, False, True])
    expected = ce + (1 - (2 * inter[present] + 1) / (total[present] + 1)).mean()
    got = segmentation_loss(logits, target)
    assert torch.allclose(got, expected, atol=1e-6)
    (g_got,) = torch.autograd.grad(got, logits)
    (g_exp,) = torch.autograd.grad(expected, logits)
    assert torch.allclose(g_got, g_exp, atol=1e-7)


def test_training_crops_are_windows_around_an_object(tiny_bop):
    from perception.data.bop import read_models
    from perception.segmentation.data import SegmentationData

    ids = sorted(read_models(tiny_bop, n_points=8))
    kw = dict(progress=False, depth=True, crop=(40, 56))
    ds = SegmentationData(tiny_bop, "train", ids, 0.5, True, 3, **kw)
    for i in range(len(ds)):
        x, y = ds[i]
        assert x.shape == (4, 40, 56) and y.shape == (40, 56)
        assert (y > 0).any(), "a window around an object holds some of it"
    again = SegmentationData(tiny_bop, "train", ids, 0.5, True, 3, **kw)
    assert torch.equal(ds[0][0], again[0][0]), "same seed, same window"
    full = SegmentationData(tiny_bop, "train", ids, 0.5, False, 3, **kw)
    assert full[0][1].shape != (40, 56), "validation sees whole images"


def test_several_splits_read_as_one_in_order(tiny_bop):
    from perception.data.bop import read_models
    from perception.segmentation.data import SegmentationData

    ids = sorted(read_models(tiny_bop, n_points=8))
    kw = dict(progress=False, depth=True)
    train = SegmentationData(tiny_bop, "train", ids, 0.5, False, 3, **kw)
    val = SegmentationData(tiny_bop, "val", ids, 0.5, False, 3, **kw)
    both = SegmentationData(tiny_bop, "train+val", ids, 0.5, False, 3, **kw)
    assert len(both) == len(train) + len(val) == 13
    assert torch.equal(both[len(train) - 1][1], train[len(train) - 1][1])
    assert torch.equal(both[len(train)][0], val[0][0]) and torch.equal(both[12][1], val[2][1])
    with pytest.raises(IndexError):
        both[13]
    with pytest.raises(ValueError, match="no split named"):
        SegmentationData(tiny_bop, "+", ids, 0.5, False, 3, **kw)


@pytest.mark.slow
def test_two_process_training_stops_together_on_its_time_budget(tiny_bop, tmp_path):
    """torchrun with two CPU processes (gloo): a time budget that runs out at different steps
    on each rank must stop both, not leave one waiting for the other's gradients."""
    import os
    import subprocess
    import sys

    from perception.nn import checkpoint

    out = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2"]
    cmd += ["--standalone", "-m", "perception.segmentation.train", "--data"]
    cmd += [str(tiny_bop), "--out", str(out), "--steps", "1000", "--time-budget", "3"]
    cmd += ["--batch", "2", "--crop", "48", "64", "--eval-every", "1000", "--quiet"]
    cmd += ["--hard-classes"]  # rank 0's validation reaches the other rank at the last step
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    state = checkpoint.load(out / "last.pt", "segnet")
    assert 0 < state["step"] < 1000 and state["train"]["processes"] == 2
    assert state["class_weights"] is not None and state["train"]["hard_classes"]


def test_labels_at_the_networks_size_are_centred_on_each_pixels_footprint():
    from perception.segmentation.data import labels_to_network

    labels = np.zeros((8, 8), np.uint8)
    labels[:, 3:6] = 7  # three columns wide: covers half of footprint 1, all of footprint 2
    labels[0:2, 6] = 4  # a quarter of a footprint: a minority
    small = labels_to_network(labels, 0.5)
    assert small.shape == (4, 4)
    np.testing.assert_array_equal(small[1], [0, 0, 7, 0])  # a tie goes to the lower class
    assert small[0, 3] == 0
    labels[:, 2] = 7  # now footprint 1 is all object
    np.testing.assert_array_equal(labels_to_network(labels, 0.5)[1], [0, 7, 7, 0])


def test_depth_at_the_networks_size_averages_the_valid_depths():
    from perception.segmentation.data import depth_to_network

    depth = np.array([[1.0, 3.0, 0.0, 0.0], [1.0, 3.0, 0.0, 2.0]], np.float32)
    np.testing.assert_allclose(depth_to_network(depth, 0.5), [[2.0, 2.0]])  # holes skipped
    np.testing.assert_allclose(depth_to_network(depth, 0.5, centred=False), [[1.0, 0.0]])
    assert depth_to_network(np.zeros((2, 2), np.float32), 0.5)[0, 0] == 0.0


def test_hard_class_weights_favour_the_worst_classes_without_starving_any():
    from perception.segmentation.data import hard_class_weights

    w = hard_class_weights(np.array([0.99, 0.95, 0.75, np.nan, 0.95]), share=0.5)
    assert w[0] == 0 and w[1:].sum() == pytest.approx(1.0)
    assert w[2] > w[3] > w[1] == pytest.approx(w[4])  # the unseen class takes the mean error
    assert w[1] >= 0.5 / 4  # the uniform half


def test_windows_follow_the_class_weights():
    from perception.segmentation.data import _crop

    lab = np.zeros((60, 200), np.uint8)
    lab[20:40, 10:30], lab[20:40, 170:190] = 1, 2
    rgb = np.zeros((60, 200, 3), np.uint8)
    rng = np.random.default_rng(0)
    weights = np.array([0.0, 0.0, 1.0])  # class 1 never chosen
    for _ in range(20):
        _, window, _ = _crop(rgb, lab, None, (40, 60), rng, weights)
        assert (window == 2).any() and not (window == 1).any()


def test_a_checkpoint_from_before_centred_labels_is_read_as_top_left():
    old = SegNetConfig.from_dict({"n_classes": 22, "depth": True})
    assert not old.centred and SegNetConfig(n_classes=22).centred


@pytest.mark.parametrize("centred, offset", [(True, -0.25), (False, 0.0)])
def test_learned_maps_are_placed_where_their_labels_were_sampled(centred, offset):
    """A ramp over the network's columns, upsampled to the camera's: a network trained on
    footprint-centred labels reads map column j at camera column 2j + 0.5, one trained on
    top-left labels at camera column 2j."""
    cfg = SegNetConfig(n_classes=2, centred=centred)
    seg = LearnedMasks(SegNet(cfg), [{"id": 1, "name": "a"}], torch.device("cpu"))
    ramp = torch.arange(8.0).repeat(2, 6, 1)  # (C, h, w), value = map column
    up = seg._upsample(ramp, (12, 16))
    cols = torch.arange(16.0)
    np.testing.assert_allclose(up[0, 5, 2:-2].numpy(), (cols / 2 + offset)[2:-2], atol=1e-5)


def test_error_bands_measure_how_far_wrong_pixels_lie_from_the_outline():
    import cv2

    from perception.segmentation.error_analysis import error_bands

    truth = np.zeros((40, 40), bool)
    truth[10:30, 10:30] = True
    fat = cv2.dilate(truth.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    fp, fn = error_bands(fat, truth)
    assert fp[0] == fat.sum() - truth.sum() and fp[1:].sum() == 0 and fn.sum() == 0
    shifted = np.roll(truth, 2, axis=1)  # two columns gained on the right, two lost on the left
    fp, fn = error_bands(shifted, truth)
    np.testing.assert_array_equal(fp, [20, 20, 0, 0])
    assert fn.sum() == 40 and fn[2:].sum() == 0  # the lost columns' corners touch the top too


def test_a_coarse_map_cannot_hold_a_thin_object():
    from perception.segmentation.error_analysis import resolution_bound

    block = np.zeros((48, 64), bool)
    block[8:40, 16:48] = True  # aligned with 4x4 footprints
    inter, union = resolution_bound(block, 4)
    assert inter / union > 0.95
    line = np.zeros((48, 64), bool)
    line[10:40, 30:32] = True  # two pixels wide
    inter, union = resolution_bound(line, 4)
    assert inter / union < 0.6
    assert resolution_bound(line, 2)[0] / resolution_bound(line, 2)[1] > inter / union


@pytest.mark.slow
def test_fine_tuning_starts_from_the_checkpoints_weights(tiny_bop, tiny_seg, tmp_path, capsys):
    import torch

    from perception.nn import checkpoint

    out = tmp_path / "tuned"
    args = ["--data", str(tiny_bop), "--out", str(out), "--steps", "1", "--batch", "2"]
    args += ["--eval-every", "1", "--crop", "120", "160", "--quiet", "--lr", "1e-12"]
    assert train_main([*args, "--init", str(tiny_seg)]) == 0
    start, tuned = checkpoint.load(tiny_seg)["model"], checkpoint.load(out / "last.pt")["model"]
    # The weights, not batch norm's running statistics, which a training step updates.
    weights = [k for k in start if "running_" not in k and "num_batches" not in k]
    assert all(torch.allclose(start[k].float(), tuned[k].float(), atol=1e-6) for k in weights)
    fresh = tmp_path / "fresh"
    assert train_main([*args[:3], str(fresh), *args[4:]]) == 0
    scratch = checkpoint.load(fresh / "last.pt")["model"]
    assert not all(torch.allclose(start[k].float(), scratch[k].float()) for k in weights)
    # A checkpoint of another object set is refused, naming the problem.
    ckpt = checkpoint.load(tiny_seg)
    ckpt["objects"] = ckpt["objects"][:-1]
    other = tmp_path / "other" / "seg.pt"
    checkpoint.save(other, {k: v for k, v in ckpt.items() if k != "format"})
    args[3] = str(tmp_path / "tuned_other")
    assert train_main([*args, "--init", str(other)]) == 2
    assert "start from a checkpoint of the same objects" in capsys.readouterr().err
