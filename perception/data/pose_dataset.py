"""A torch Dataset over a BOP split: one sample per visible object instance, for W-PoseNet,
DenseFusion and the refiner.

Samples come from the split's `CropCache`; augmentation (colour, translation, depth noise,
occluders) happens per sample, seeded by (seed, epoch, index).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import ConcatDataset, Dataset

from perception.data.augmentation import DEFAULT_AUGMENTATION, Augmentation, remix_colours
from perception.data.bop import BopModel, BopSplit, read_models
from perception.data.crops import DEFAULT_CROP, CropCache, CropConfig, MaskPredictor
from perception.data.images import IMAGENET_MEAN, IMAGENET_STD
from perception.data.views import chunk_folders, is_views_split


@dataclass(frozen=True)
class SampleConfig:
    """How each sample is cut, how many points it holds, and how it is augmented."""

    crop: CropConfig = DEFAULT_CROP
    n_points: int = 500  # observed points per sample, drawn from the instance's cached points
    n_model_points: int = 500  # model points for the pose loss and metrics
    augmentation: Augmentation = DEFAULT_AUGMENTATION
    seed: int = 0  # with the epoch and the index, seeds each sample's augmentation


EVALUATION = SampleConfig(augmentation=Augmentation.none())


class PoseDataset(Dataset):
    """Samples for W-PoseNet, DenseFusion and the refiner.

    `objects` fixes the class index of each BOP obj_id (the network's output head);
    instances of other objects are left out. `masks` (e.g. `LearnedMasks`) replaces the
    dataset's masks by predicted ones; `depth_noise` applies the sensor noise model to the
    split's clean depth (for evaluation).
    """

    def __init__(
        self,
        root: Path,
        split: str,
        objects: list[int],
        sample: SampleConfig = SampleConfig(),
        masks: MaskPredictor | None = None,
        depth_noise: bool = False,
        cache_root: Path | None = None,
        progress: bool = True,
    ):
        self.models: dict[int, BopModel] = read_models(root)
        # A data set of some of the network's objects (a user's scanned few) is evaluated on
        # those; one with none of them is another object set.
        if not any(o in self.models for o in objects):
            raise ValueError(
                f"none of the objects {list(objects)} has a model in {root}/models: this data "
                "set holds another object set than the network was trained on"
            )
        self.objects = list(objects)
        self.class_of = {o: k for k, o in enumerate(self.objects)}
        if is_views_split(Path(root) / split):
            # Crops cut when the views were rendered (perception.generate_views).
            if masks is not None or depth_noise:
                raise ValueError(
                    f"{root}/{split} holds rendered views: their crops use the true masks and "
                    "clean depth; evaluate on a split of frames instead"
                )
            self.split = None
            self.caches = [CropCache(f) for f in chunk_folders(Path(root) / split)]
            if not self.caches:
                raise ValueError(f"{root}/{split} has no complete chunk of views yet")
        else:
            self.split = BopSplit(root, split)
            self.cache = CropCache.build(
                self.split, sample.crop, cache_root, progress, masks, depth_noise
            )
            self.caches = [self.cache]
        rows = [
            (c, k)
            for c, cache in enumerate(self.caches)
            for k in np.nonzero(np.isin(np.asarray(cache.arrays["obj_id"]), self.objects))[0]
        ]
        self.indices = np.asarray(rows, dtype=np.int64).reshape(-1, 2)
        # Each instance's number over all caches: with the epoch, it seeds its augmentation.
        self.offsets = np.cumsum([0] + [len(cache) for cache in self.caches])
        self.sample, self.cfg = sample, sample.crop
        self.n_points, self.n_model_points = sample.n_points, sample.n_model_points
        self.aug, self.seed, self.epoch = sample.augmentation, sample.seed, 0

    def __len__(self) -> int:
        return len(self.indices)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        ci, k = (int(x) for x in self.indices[i])
        a = self.caches[ci].arrays
        rng = np.random.default_rng((self.seed, self.epoch, int(self.offsets[ci]) + k))
        crop = np.array(a["rgb"][k], dtype=np.float32) / 255.0
        count = int(a["count"][k])
        pts, choose = np.array(a["points"][k, :count]), np.array(a["choose"][k, :count])
        pose = np.asarray(a["pose"][k])
        R, t = pose[:, :3].astype(np.float32), pose[:, 3].astype(np.float32)
        obj_id = int(a["obj_id"][k])
        model = self.models[obj_id]
        c = self.cfg.crop
        if crop.shape[0] != c:
            crop, choose = _rescale(crop, choose, c)

        if self.aug.occluder > 0 and rng.random() < self.aug.occluder:
            # An occluder over up to half the crop, from one side: hide its pixels and points.
            w, h = rng.integers(c // 4, c // 2, 2)
            x0, y0 = rng.integers(0, c - w), rng.integers(0, c - h)
            inside = (
                (choose % c >= x0)
                & (choose % c < x0 + w)
                & (choose // c >= y0)
                & (choose // c < y0 + h)
            )
            if (~inside).sum() >= self.cfg.min_points:
                crop[y0 : y0 + h, x0 : x0 + w] = rng.random(3)
                pts, choose = pts[~inside], choose[~inside]
        if self.aug.appearance > 0:
            # Its own stream, so that turning the remix on changes a sample's colours only.
            remix = np.random.default_rng((self.seed, self.epoch, int(self.offsets[ci]) + k, 1))
            if remix.random() < self.aug.appearance:
                crop = remix_colours(crop, remix)
        if self.aug.colourless > 0:
            blank = np.random.default_rng((self.seed, self.epoch, int(self.offsets[ci]) + k, 2))
            if blank.random() < self.aug.colourless:
                crop = np.broadcast_to(blank.random(3).astype(np.float32), crop.shape).copy()
        if self.aug.colour > 0:
            gain = 1 + rng.uniform(-self.aug.colour, self.aug.colour, 3)
            bright = rng.uniform(-self.aug.colour, self.aug.colour) * 0.5
            crop = np.clip(crop * gain + bright, 0, 1)

        sel = rng.choice(len(pts), self.n_points, replace=len(pts) < self.n_points)
        pts, choose = pts[sel], choose[sel]
        canonical = (pts - t) @ R  # each observed point in the model frame: the DCM target
        if self.aug.depth_noise > 0:
            rays = pts / np.linalg.norm(pts, axis=1, keepdims=True)
            pts = pts + rays * rng.normal(0, self.aug.depth_noise, (len(pts), 1))
        if self.aug.translation > 0:
            shift = rng.uniform(-self.aug.translation, self.aug.translation, 3).astype(np.float32)
            pts, t = pts + shift, t + shift
        mp = model.points[rng.choice(len(model.points), self.n_model_points, replace=False)]
        mp = mp.astype(np.float32)
        rgb = (crop - IMAGENET_MEAN) / IMAGENET_STD
        return {
            "rgb": torch.from_numpy(np.ascontiguousarray(rgb.transpose(2, 0, 1), np.float32)),
            "points": torch.from_numpy(pts.astype(np.float32)),
            "choose": torch.from_numpy(choose.astype(np.int64)),
            "model_points": torch.from_numpy(mp),
            "target": torch.from_numpy((mp @ R.T + t).astype(np.float32)),
            "R": torch.from_numpy(R),
            "t": torch.from_numpy(t.astype(np.float32)),
            "canonical": torch.from_numpy(canonical.astype(np.float32)),
            "obj": torch.tensor(self.class_of[obj_id]),
            "obj_id": torch.tensor(obj_id),
            "symmetric": torch.tensor(model.symmetric),
            "visib_fract": torch.tensor(float(a["visib_fract"][k])),
            "invisib_surface": torch.tensor(float(a["invisib_surface"][k])),
        }


def _rescale(crop: np.ndarray, choose: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
    """A crop cut at another size (views are cut once, at 96 pixels) resized to `size`, and its
    points' pixel indices moved with it."""
    import cv2

    old = crop.shape[0]
    small = cv2.resize(crop, (size, size), interpolation=cv2.INTER_AREA)
    v = ((choose // old + 0.5) * size / old).astype(np.int64)
    u = ((choose % old + 0.5) * size / old).astype(np.int64)
    return small, np.clip(v, 0, size - 1) * size + np.clip(u, 0, size - 1)


class JoinedDataset(ConcatDataset):
    """Several splits' samples as one (frames and views), each seeded by its own epoch."""

    def set_epoch(self, epoch: int) -> None:
        for d in self.datasets:
            d.set_epoch(epoch)
