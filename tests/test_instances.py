"""Instance masks named by the models: object regions at depth edges, their identification, and
a user's own model folder that the segmentation network has never seen."""

from __future__ import annotations

import json

import numpy as np
import pytest

from perception.segmentation.regions import RegionConfig, depth_edges, object_regions

OWN = ("003_cracker_box", "005_tomato_soup_can", "011_banana", "025_mug")


def _two_boxes() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A table at 1 m (a gentle slope: no edge) and two boxes touching in the image, one 5 cm
    nearer than the other."""
    rows = np.arange(120)[:, None]
    depth = np.broadcast_to(1.0 + 0.0005 * rows, (120, 160)).copy()
    a = np.zeros(depth.shape, bool)
    b = np.zeros(depth.shape, bool)
    a[30:90, 20:80] = True
    b[30:90, 80:140] = True
    depth[a] = 0.90
    depth[b] = 0.95
    return depth, a, b, a | b


def test_touching_objects_at_two_depths_are_two_regions():
    depth, a, b, fg = _two_boxes()
    regions = object_regions(fg, depth)
    assert len(regions) == 2
    for truth in (a, b):
        best = max((r & truth).sum() / (r | truth).sum() for r in regions)
        assert best > 0.97


def test_a_smooth_slope_is_not_an_edge_and_a_crumb_is_dropped():
    depth, _, _, _ = _two_boxes()
    assert not depth_edges(depth, 0.01)[5:25, 5:155].any()  # the sloping table
    fg = np.zeros(depth.shape, bool)
    fg[5:25, 5:155] = True  # one object lying along the slope
    fg[100:104, 150:154] = True  # 16 isolated pixels
    regions = object_regions(fg, depth, RegionConfig())
    assert len(regions) == 1 and regions[0][5:25, 5:155].all()


def test_regions_refuse_depth_of_another_size():
    with pytest.raises(ValueError, match="differ in size"):
        object_regions(np.zeros((4, 4), bool), np.zeros((4, 5)))


def _own_models(tmp_path) -> tuple:
    """The embedded models of OWN under names no network was trained on."""
    from scenes.objects.object_set import embedded_model
    from scenes.objects.ycb_layout import write_models

    models = [embedded_model(n) for n in OWN]
    write_models(models, tmp_path)
    root = tmp_path / "models"
    entries, names = [], {}
    for k, m in enumerate(models):
        new = f"my_object_{k}"
        (root / m.name).rename(root / new)
        names[new] = m.name
        entries.append(
            {"name": new, "id": m.info.id, "mass_g": m.info.mass_g, "symmetric": m.info.symmetric}
        )
    (root / "objects.json").write_text(json.dumps(entries))
    return root, names


@pytest.mark.slow
def test_a_users_own_models_are_segmented_without_retraining(tmp_path):
    """None of the folder's names is a class of the segmentation network, so every mask comes
    from its foreground and the models' identification."""
    from perception.segmentation.instances import InstanceMasks
    from perception.verification.models import from_object_set
    from scenes import build_scene

    root, _ = _own_models(tmp_path)
    with build_scene(
        "ycb_table", seed=7, models=root, objects=tuple(f"my_object_{k}" for k in range(4))
    ) as scene:
        frame = scene.render()
    source = InstanceMasks.from_checkpoint(from_object_set(root))
    assert not set(source.names) & {o["name"] for o in source.net.objects}
    masks, _ = source.masks(frame.rgb, frame.depth, frame.K)
    seen = [o for o in frame.objects if o.px_count_visible > 800]
    assert len(seen) >= 3
    ious = {}
    for o in seen:
        m = masks.get(o.name, np.zeros_like(o.mask_visible))
        ious[o.name] = (m & o.mask_visible).sum() / (m | o.mask_visible).sum()
    assert min(ious.values()) > 0.7, ious


def test_w_posenet_refuses_objects_it_was_not_trained_on_and_names_the_way_out(tmp_path):
    from grasp_demo.episodes.pose_sources import PoseSource
    from scenes import build_scene

    root, _ = _own_models(tmp_path)
    with build_scene("ycb_table", seed=7, models=root, objects=("my_object_0",)) as scene:
        with pytest.raises(ValueError, match="icp\\+verify"):
            PoseSource("wposenet+verify", scene)
        assert PoseSource("icp+verify", scene).kind == "icp+verify"
