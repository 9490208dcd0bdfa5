import numpy as np
import pytest
import torch
import torch.nn.functional as F

from perception.nn.segnet import SegNet, SegNetConfig
from perception.segmentation.guided_filter import (
    GuidedRefinement,
    box_mean,
    coefficients,
    near_change,
    refine_labels,
)
from perception.segmentation.mask_source import LearnedMasks, pipeline_key


@pytest.mark.parametrize("r", [1, 2, 5])
def test_box_mean_is_the_mean_over_the_window_inside_the_image(r):
    x = np.random.default_rng(r).random((17, 23, 3)).astype(np.float32)
    brute = np.empty_like(x)
    for v in range(17):
        for u in range(23):
            brute[v, u] = x[max(0, v - r) : v + r + 1, max(0, u - r) : u + r + 1].mean((0, 1))
    assert np.allclose(box_mean(x, r), brute, atol=1e-6)
    assert np.allclose(box_mean(x[..., 0], r), brute[..., 0], atol=1e-6)


def test_the_filter_of_a_map_that_is_a_linear_function_of_the_guide_returns_it():
    # The guided filter's model is q = a . I + b per window: such a p passes through unchanged.
    guide = np.random.default_rng(0).random((20, 20, 3)).astype(np.float32)
    p = 0.3 * guide[..., 0] - 0.2 * guide[..., 1] + 0.1 * guide[..., 2] + 0.4
    a, b = coefficients(guide, p[..., None], 2, 1e-7)
    q = (a[..., 0] * guide).sum(-1) + b[..., 0]
    assert np.allclose(q, p, atol=1e-3)


def test_near_change_marks_the_pixels_within_r_of_another_label():
    labels = torch.zeros(9, 9, dtype=torch.long)
    labels[:, 5:] = 1
    band = near_change(labels, 2)
    assert band[:, 3:7].all() and not band[:, :3].any() and not band[:, 7:].any()


def test_the_refined_outline_follows_the_images_edge_not_the_coarse_map():
    # Camera 64x64, the object's edge at column 37; the coarse map (1/4 resolution) can only
    # put its edge at a multiple of 4, and bilinear upsampling blurs it further.
    image = np.zeros((64, 64, 3), np.uint8)
    image[:, 37:, 0] = 255  # the object is red, the table black
    coarse = torch.zeros(2, 16, 16)
    coarse[1, :, 10:] = 1.0  # the network's object starts at camera column 40
    coarse[0] = 1 - coarse[1]
    labels = refine_labels(coarse, image, GuidedRefinement(radius=8, eps=1e-4, subsample=4))
    assert (labels[:, :37] == 0).all() and (labels[:, 37:] == 1).all()
    unrefined = F.interpolate(coarse[None], size=(64, 64), mode="bilinear")[0].argmax(0)
    assert (unrefined[:, 37:40] == 0).all()  # what the refinement corrected


def test_labels_name_the_callers_classes_when_some_are_absent():
    image = np.zeros((64, 64, 3), np.uint8)
    image[:, 37:, 0] = 255
    p = torch.zeros(4, 16, 16)  # classes 0 and 2 absent from the coarse map
    p[3, :, 10:] = 1.0
    p[1] = 1 - p[3]
    labels = refine_labels(p, image, GuidedRefinement())
    assert (labels[:, :37] == 1).all() and (labels[:, 37:] == 3).all()


def test_one_class_everywhere_stays_that_class():
    p = torch.ones(1, 12, 16)
    image = np.random.default_rng(0).integers(0, 255, (48, 64, 3), dtype=np.uint8)
    labels = refine_labels(p, image, GuidedRefinement())
    assert labels.shape == (48, 64) and (labels == 0).all()


def test_settings_that_cannot_work_are_refused():
    with pytest.raises(ValueError, match="radius >= subsample"):
        GuidedRefinement(radius=2, subsample=4)
    with pytest.raises(ValueError, match="eps > 0"):
        GuidedRefinement(eps=0.0)


def test_masks_with_and_without_the_filter_are_cached_apart():
    assert pipeline_key(GuidedRefinement()) != pipeline_key(None)
    assert pipeline_key(GuidedRefinement(eps=1e-3)) != pipeline_key(GuidedRefinement())


def test_learned_masks_with_the_filter_give_a_class_map_at_camera_size():
    torch.manual_seed(0)
    cfg = SegNetConfig(n_classes=4, widths=(8, 8, 8, 8), depth=True)
    objects = [{"id": i, "name": str(i)} for i in (1, 2, 3)]
    rgb = np.random.default_rng(0).integers(0, 255, (96, 128, 3), dtype=np.uint8)
    depth = np.ones((96, 128), np.float32)
    for guided in (GuidedRefinement(), None):
        seg = LearnedMasks(SegNet(cfg), objects, torch.device("cpu"), guided=guided)
        labels, confidence = seg.classify(rgb, depth)
        assert labels.shape == confidence.shape == (96, 128) and labels.max() < 4
