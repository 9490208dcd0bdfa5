"""Images (and depth) and class maps of BOP splits at the network's scale, decoded once into
memory-mapped arrays, with per-sample colour, depth and flip augmentation and optional
object-centred crops, seeded by (seed, epoch, index)."""

from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from perception.data.bop import BopSplit
from perception.data.images import IMAGENET_MEAN, IMAGENET_STD


def label_map(
    split: BopSplit, scene_id: int, im_id: int, class_of: dict[int, int], shape: tuple[int, int]
) -> np.ndarray:
    """(H, W) uint8: 0 background, k for the object whose class index is k."""
    labels = np.zeros(shape, np.uint8)
    for inst in split.instances_of(scene_id, im_id):
        if inst.obj_id in class_of:
            labels[split.mask_visib(inst)] = class_of[inst.obj_id]
    return labels


def _network_size(image: np.ndarray, scale: float) -> tuple[int, int]:
    """(width, height) of the network's input, as cv2.resize takes it."""
    h, w = image.shape[:2]
    return int(round(w * scale)), int(round(h * scale))


def to_network(rgb: np.ndarray, scale: float) -> np.ndarray:
    """Full-resolution uint8 RGB -> the network's input size, uint8."""
    return cv2.resize(rgb, _network_size(rgb, scale), interpolation=cv2.INTER_AREA)


# Depth enters the network as (d - offset) / range: the tabletop lies 0.5 to 1.5 m away.
DEPTH_OFFSET_M = 1.0
DEPTH_RANGE_M = 0.5


def labels_to_network(labels: np.ndarray, scale: float) -> np.ndarray:
    """Full-resolution class map -> the network's size: each pixel takes the class that covers
    most of its footprint (ties to the lower class index, the background first).

    Nearest-neighbour resampling would take each footprint's top-left pixel, half a camera
    pixel off the image's area-averaged colour: masks learned from such labels come out shifted
    by that much, which costs thin objects (the scissors) two points of IoU.
    """
    size = _network_size(labels, scale)
    best = np.full(size[::-1], -1.0, np.float32)
    out = np.zeros(size[::-1], np.uint8)
    for k in np.unique(labels):
        area = cv2.resize((labels == k).astype(np.float32), size, interpolation=cv2.INTER_AREA)
        better = area > best
        out[better], best[better] = k, area[better]
    return out


def depth_to_network(depth: np.ndarray, scale: float, centred: bool = True) -> np.ndarray:
    """Full-resolution depth (metres, 0 where missing) -> the network's input size.

    `centred`: the mean of the valid depths over each pixel's footprint (0 where none is
    valid), aligned with the area-averaged colour as `labels_to_network` is; otherwise the
    footprint's top-left pixel (nearest), which networks trained before that read.
    """
    size = _network_size(depth, scale)
    d = depth.astype(np.float32)
    if not centred:
        return cv2.resize(d, size, interpolation=cv2.INTER_NEAREST)
    valid = (d > 0).astype(np.float32)
    total = cv2.resize(d * valid, size, interpolation=cv2.INTER_AREA)
    share = cv2.resize(valid, size, interpolation=cv2.INTER_AREA)
    return np.where(share > 0, total / np.maximum(share, 1e-6), 0.0).astype(np.float32)


def normalise(rgb_small: np.ndarray, depth_small: np.ndarray | None = None) -> torch.Tensor:
    """(3, h, w) normalised colour, or (4, h, w) with depth; missing depth (0) becomes 0."""
    x = (rgb_small.astype(np.float32) / 255.0 - IMAGENET_MEAN) / IMAGENET_STD
    x = x.transpose(2, 0, 1)
    if depth_small is not None:
        d = depth_small.astype(np.float32)
        d = np.where(d > 0, (d - DEPTH_OFFSET_M) / DEPTH_RANGE_M, 0.0).astype(np.float32)
        x = np.concatenate([x, d[None]], axis=0)
    return torch.from_numpy(np.ascontiguousarray(x, dtype=np.float32))


class SegmentationData(Dataset):
    def __init__(
        self,
        root: Path,
        split: str,
        class_ids: list[int],
        scale: float = 0.5,
        augment: bool = True,
        seed: int = 0,
        cache_root: Path | None = None,
        progress: bool = True,
        depth: bool = False,
        crop: tuple[int, int] | None = None,
    ):
        """`split`: one split, or several joined by "+" ("train+train_pile"), read as one, each
        decoded into its own cache. `crop` (height, width at the network's scale): when
        augmenting, each sample is a window of that size around a pixel of one of its objects
        (chosen uniformly among the objects present, so that small objects are seen as often
        as large ones)."""
        names = [s for s in split.split("+") if s]
        if not names:
            raise ValueError(f"no split named in {split!r}: give one, or several joined by '+'")
        self.class_ids = list(class_ids)
        self.class_of = {o: k + 1 for k, o in enumerate(self.class_ids)}
        self.scale, self.augment, self.seed, self.epoch = scale, augment, seed, 0
        self.with_depth, self.crop = depth, crop
        # Per class, how often a window centres on that class when present (`hard_class_weights`);
        # None: uniformly among the objects present.
        self.class_weights: np.ndarray | None = None
        self.parts = [self._part(root, name, cache_root, progress) for name in names]
        self._starts = np.cumsum([0] + [len(rgb) for rgb, _, _ in self.parts])

    def _part(self, root: Path, split: str, cache_root: Path | None, progress: bool) -> tuple:
        """(rgb, labels, depth or None) of one split, memory-mapped from its cache."""
        bop = BopSplit(root, split)
        folder = (Path(cache_root) if cache_root else Path(root) / "cache") / (
            f"seg_{split}_{len(bop.images)}_{self.scale}_{'-'.join(map(str, self.class_ids))}"
            + ("_depth" if self.with_depth else "")
            + "_centred"  # labels_to_network; caches without it hold top-left labels
        )
        if not (folder / "meta.json").exists():
            self._build(bop, folder, progress)
        rgb = np.load(folder / "rgb.npy", mmap_mode="r")
        labels = np.load(folder / "labels.npy", mmap_mode="r")
        dep = np.load(folder / "depth.npy", mmap_mode="r") if self.with_depth else None
        return rgb, labels, dep

    def _build(self, bop: BopSplit, folder: Path, progress: bool) -> None:
        from tqdm import tqdm

        images = bop.images
        first = to_network(bop.rgb(*images[0]), self.scale)
        h, w = first.shape[:2]
        tmp = folder.with_name(folder.name + f".tmp{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        rgb = np.lib.format.open_memmap(tmp / "rgb.npy", "w+", np.uint8, (len(images), h, w, 3))
        lab = np.lib.format.open_memmap(tmp / "labels.npy", "w+", np.uint8, (len(images), h, w))
        dep = None
        if self.with_depth:  # float16 metres: half a millimetre at 1 m, half the disk
            shape = (len(images), h, w)
            dep = np.lib.format.open_memmap(tmp / "depth.npy", "w+", np.float16, shape)
        for k, (sid, iid) in enumerate(
            tqdm(images, desc=f"decoding {bop.split}", unit="image", disable=not progress)
        ):
            full = bop.rgb(sid, iid)
            rgb[k] = to_network(full, self.scale)
            labels = label_map(bop, sid, iid, self.class_of, full.shape[:2])
            lab[k] = labels_to_network(labels, self.scale)
            if dep is not None:
                dep[k] = depth_to_network(bop.depth(sid, iid), self.scale)
        for arr in (rgb, lab, dep):
            if arr is not None:
                arr.flush()
        del rgb, lab, dep
        (tmp / "meta.json").write_text(json.dumps({"images": len(images), "scale": self.scale}))
        shutil.rmtree(folder, ignore_errors=True)
        os.replace(tmp, folder)

    def __len__(self) -> int:
        return int(self._starts[-1])

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def _arrays(self, i: int) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        if not 0 <= i < len(self):
            raise IndexError(f"sample {i} of {len(self)}")
        k = int(np.searchsorted(self._starts, i, side="right")) - 1
        rgb, labels, depth = self.parts[k]
        j = i - int(self._starts[k])
        return (
            np.array(rgb[j]),
            np.array(labels[j]),
            np.array(depth[j], np.float32) if depth is not None else None,
        )

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        rgb, lab, depth = self._arrays(i)
        if self.augment:
            rng = np.random.default_rng((self.seed, self.epoch, i))
            gain = 1 + rng.uniform(-0.25, 0.25, 3)
            rgb = np.clip(rgb * gain + rng.uniform(-20, 20), 0, 255).astype(np.uint8)
            if depth is not None:  # a sensor's noise, and its holes
                noisy = depth + rng.normal(0, 0.002, depth.shape).astype(np.float32)
                depth = np.where(rng.random(depth.shape) < 0.01, 0.0, noisy)
            if self.crop is not None:
                rgb, lab, depth = _crop(rgb, lab, depth, self.crop, rng, self.class_weights)
            if rng.random() < 0.5:
                rgb, lab = rgb[:, ::-1], lab[:, ::-1]
                depth = depth[:, ::-1] if depth is not None else None
        x = normalise(rgb, depth)
        return x, torch.from_numpy(np.ascontiguousarray(lab).astype(np.int64))


def _crop(
    rgb: np.ndarray,
    lab: np.ndarray,
    depth: np.ndarray | None,
    size: tuple[int, int],
    rng: np.random.Generator,
    class_weights: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A `size` window around a random pixel of a random object present (anywhere when the image
    has none), shifted by up to a quarter of the window so that objects are not always central.
    The object is drawn uniformly among those present, or in proportion to `class_weights`."""
    h, w = lab.shape
    ch, cw = min(size[0], h), min(size[1], w)
    present = np.flatnonzero(np.bincount(lab.reshape(-1))[1:]) + 1
    if len(present):
        p = None
        if class_weights is not None:
            p = class_weights[present] / class_weights[present].sum()
        ys, xs = np.nonzero(lab == rng.choice(present, p=p))
        k = rng.integers(len(ys))
        cy = ys[k] + rng.integers(-ch // 4, ch // 4 + 1)
        cx = xs[k] + rng.integers(-cw // 4, cw // 4 + 1)
    else:
        cy, cx = rng.integers(h), rng.integers(w)
    y0 = int(np.clip(cy - ch // 2, 0, h - ch))
    x0 = int(np.clip(cx - cw // 2, 0, w - cw))
    window = (slice(y0, y0 + ch), slice(x0, x0 + cw))
    return rgb[window], lab[window], depth[window] if depth is not None else None


def hard_class_weights(iou: np.ndarray, share: float = 0.5) -> np.ndarray:
    """Window weights per class (index 0, the background, unused) from per-class IoU: a
    `share` of the windows goes to the objects in proportion to their error 1 - IoU, the rest
    uniformly, so that no object is starved. Classes without an IoU (never seen in
    validation) take the mean error.

        w_k = (1 - share) / K + share * e_k / sum_j e_j,   e_k = 1 - IoU_k
    """
    err = 1 - np.asarray(iou, np.float64)[1:]
    err = np.where(np.isfinite(err), err, np.nanmean(err) if np.isfinite(err).any() else 1.0)
    err = np.clip(err, 1e-6, None)
    return np.concatenate([[0.0], (1 - share) / len(err) + share * err / err.sum()])
