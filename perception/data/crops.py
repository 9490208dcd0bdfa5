"""Instance crops: each visible object cut out by its box into a fixed-size colour crop and its
back-projected mask points, and `CropCache`, every usable instance of a split decoded once into
memory-mapped arrays (decoding PNGs would otherwise bound training on this CPU)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Protocol

import cv2
import numpy as np

from perception.data.bop import BopInstance, BopSplit
from scenes.outputs import remove_stale_temporaries


@dataclass(frozen=True)
class CropConfig:
    crop: int = 96  # side of the square crop, pixels (a multiple of 8)
    margin: float = 0.1  # the visible box grows by this share on each side
    cache_points: int = 1000  # points kept per instance, drawn uniformly from the mask
    min_points: int = 50  # instances with fewer valid depth pixels are not samples
    min_visib_fract: float = 0.1


DEFAULT_CROP = CropConfig()


class MaskPredictor(Protocol):
    """Masks from the image instead of the dataset's own (e.g. the segmentation network)."""

    @property
    def cache_key(self) -> str:
        """Names what decides the masks (weights and pipeline), so caches never mix them."""

    def object_masks(
        self, rgb: np.ndarray, depth: np.ndarray, K: np.ndarray
    ) -> dict[int, np.ndarray]:
        """obj_id -> (H, W) bool mask for each object found."""


def crop_box(bbox: tuple[int, int, int, int], margin: float, width: int, height: int):
    """Square-ish box around (x, y, w, h) grown by `margin`, clipped to the image."""
    x, y, w, h = bbox
    cx, cy = x + w / 2, y + h / 2
    hw, hh = w * (0.5 + margin), h * (0.5 + margin)
    x0, x1 = int(max(0, np.floor(cx - hw))), int(min(width, np.ceil(cx + hw)))
    y0, y1 = int(max(0, np.floor(cy - hh))), int(min(height, np.ceil(cy + hh)))
    return x0, y0, max(x1, x0 + 1), max(y1, y0 + 1)


def crop_instance(
    rgb: np.ndarray,
    depth: np.ndarray,
    mask: np.ndarray,
    K: np.ndarray,
    bbox,
    cfg: CropConfig,
    rng: np.random.Generator,
):
    """The fixed-size crop, up to cfg.cache_points (points, crop pixel index), and the count.

    Shared by the training cache and the inference API so that both see the same input.
    """
    h, w = depth.shape
    x0, y0, x1, y1 = crop_box(bbox, cfg.margin, w, h)
    crop = cv2.resize(rgb[y0:y1, x0:x1], (cfg.crop, cfg.crop), interpolation=cv2.INTER_LINEAR)
    # NaN or infinite depth is missing depth, like 0: never a point.
    vs, us = np.nonzero(mask & np.isfinite(depth) & (depth > 0))
    count = len(vs)
    if count > cfg.cache_points:
        keep = rng.choice(count, cfg.cache_points, replace=False)
        vs, us = vs[keep], us[keep]
    z = depth[vs, us].astype(np.float64)
    pts = np.stack([(us - K[0, 2]) / K[0, 0] * z, (vs - K[1, 2]) / K[1, 1] * z, z], 1)
    cu = np.clip(((us - x0 + 0.5) * cfg.crop / (x1 - x0)).astype(int), 0, cfg.crop - 1)
    cv = np.clip(((vs - y0 + 0.5) * cfg.crop / (y1 - y0)).astype(int), 0, cfg.crop - 1)
    return crop, pts.astype(np.float32), (cv * cfg.crop + cu).astype(np.int32), count


def _bbox(mask: np.ndarray) -> tuple[int, int, int, int] | None:
    ys, xs = np.nonzero(mask)
    if len(xs) == 0:
        return None
    return int(xs.min()), int(ys.min()), int(np.ptp(xs) + 1), int(np.ptp(ys) + 1)


class CropCache:
    """Pre-decoded crops and points of every usable instance of a split, memory-mapped."""

    FILES = ("rgb", "points", "choose", "count", "obj_id", "pose", "visib_fract")
    # caches written before it lack it: each instance's invisible surface then reads -1
    OPTIONAL = ("invisib_surface",)

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.meta = json.loads((self.folder / "meta.json").read_text())
        self.arrays = {k: np.load(self.folder / f"{k}.npy", mmap_mode="r") for k in self.FILES}
        for k in self.OPTIONAL:
            path = self.folder / f"{k}.npy"
            n = len(self.arrays["count"])
            self.arrays[k] = np.load(path, mmap_mode="r") if path.exists() else np.full(n, -1.0)

    def __len__(self) -> int:
        return len(self.arrays["count"])

    @classmethod
    def write(cls, folder: Path, arrays: dict[str, np.ndarray], meta: dict) -> CropCache:
        """A complete cache from arrays in memory, written beside `folder` and renamed into
        place, so that a stop never leaves a partial one."""
        folder = Path(folder)
        tmp = folder.with_name(folder.name + f".tmp{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        for name in cls.FILES + tuple(k for k in cls.OPTIONAL if k in arrays):
            np.save(tmp / f"{name}.npy", arrays[name])
        (tmp / "meta.json").write_text(json.dumps({**meta, "instances": len(arrays["count"])}))
        if folder.exists():
            shutil.rmtree(folder)  # an incomplete leftover: complete ones are never rewritten
        os.replace(tmp, folder)
        return cls(folder)

    @staticmethod
    def key(
        split: BopSplit, cfg: CropConfig, masks: str = "oracle", depth_noise: bool = False
    ) -> str:
        ident = {
            "root": str(split.root.resolve()),
            "split": split.split,
            "images": len(split.images),
            "cfg": asdict(cfg),
            "masks": masks,
            "depth_noise": depth_noise,
        }
        ident = json.dumps(ident, sort_keys=True)
        return hashlib.sha256(ident.encode()).hexdigest()[:16]

    @classmethod
    def build(
        cls,
        split: BopSplit,
        cfg: CropConfig,
        cache_root: Path | None = None,
        progress: bool = True,
        masks: MaskPredictor | None = None,
        depth_noise: bool = False,
    ) -> CropCache:
        """The split's cache, decoded now unless it exists. `masks` replaces the dataset's
        masks by predicted ones; `depth_noise` passes every depth image through the sensor
        noise model first, seeded by its (scene, image) ids."""
        cache_root = Path(cache_root) if cache_root else split.root / "cache"
        name = masks.cache_key if masks is not None else "oracle"
        folder = cache_root / f"{split.split}_{cls.key(split, cfg, name, depth_noise)}"
        if (folder / "meta.json").exists():
            return cls(folder)
        remove_stale_temporaries(folder.parent, folder.name)  # a killed decoder's
        tmp = folder.with_name(folder.name + f".tmp{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        kept = _decode(split, cfg, tmp, progress, masks, depth_noise)
        (tmp / "meta.json").write_text(
            json.dumps(
                {
                    "crop": asdict(cfg),
                    "instances": kept,
                    "root": str(split.root),
                    "split": split.split,
                }
            )
        )
        if (folder / "meta.json").exists():
            # Another process (a parallel evaluation job) built the same cache meanwhile.
            shutil.rmtree(tmp)
            return cls(folder)
        if folder.exists():
            shutil.rmtree(folder)  # an incomplete leftover
        os.replace(tmp, folder)
        return cls(folder)


def _instances_by_image(split: BopSplit, cfg: CropConfig) -> dict[tuple[int, int], list]:
    usable = [
        i for i in split.instances if i.visib_fract < 0 or i.visib_fract >= cfg.min_visib_fract
    ]
    by_image: dict[tuple[int, int], list[BopInstance]] = {}
    for inst in usable:
        by_image.setdefault((inst.scene_id, inst.im_id), []).append(inst)
    return by_image


def _decode(
    split: BopSplit,
    cfg: CropConfig,
    folder: Path,
    progress: bool,
    masks: MaskPredictor | None,
    depth_noise: bool,
) -> int:
    """Write every usable instance's arrays into `folder`; the number kept."""
    from tqdm import tqdm

    by_image = _instances_by_image(split, cfg)
    n, c = sum(len(v) for v in by_image.values()), cfg.cache_points
    big = {
        "rgb": np.lib.format.open_memmap(
            folder / "rgb.npy", "w+", np.uint8, (n, cfg.crop, cfg.crop, 3)
        ),
        "points": np.lib.format.open_memmap(folder / "points.npy", "w+", np.float32, (n, c, 3)),
        "choose": np.lib.format.open_memmap(folder / "choose.npy", "w+", np.int32, (n, c)),
    }
    small = {
        "count": np.zeros(n, np.int32),
        "obj_id": np.zeros(n, np.int32),
        "pose": np.zeros((n, 3, 4), np.float64),
        "visib_fract": np.zeros(n, np.float32),
        "invisib_surface": np.zeros(n, np.float32),
    }
    rng = np.random.default_rng(0)
    k = 0
    images = tqdm(
        sorted(by_image.items()), desc=f"decoding {split.split}", unit="image", disable=not progress
    )
    for (sid, iid), insts in images:
        rgb, depth, K = split.rgb(sid, iid), split.depth(sid, iid), split.K(sid, iid)
        if depth_noise:
            depth = noisy_depth(depth, K, sid, iid)
        predicted = masks.object_masks(rgb, depth, K) if masks is not None else None
        for inst in insts:
            if predicted is None:
                mask, bbox = split.mask_visib(inst), inst.bbox_visib
            else:
                mask = predicted.get(inst.obj_id, np.zeros(depth.shape, bool))
                bbox = _bbox(mask)
                if bbox is None:
                    continue  # not found: the evaluation counts it as a failure
            crop, pts, choose, total = crop_instance(rgb, depth, mask, K, bbox, cfg, rng)
            if total < cfg.min_points:
                continue
            m = len(pts)
            big["rgb"][k], big["points"][k, :m], big["choose"][k, :m] = crop, pts, choose
            small["count"][k], small["obj_id"][k] = m, inst.obj_id
            small["visib_fract"][k] = inst.visib_fract
            small["invisib_surface"][k] = inst.invisib_surface
            small["pose"][k] = np.hstack([inst.R, inst.t[:, None]])
            k += 1
    for a in big.values():
        a.flush()
    del big
    _trim(folder, small, k)
    return k


def _trim(folder: Path, small: dict[str, np.ndarray], k: int) -> None:
    """Keep the first `k` instances: rewrite the big arrays, save the small ones."""
    for name in ("rgb", "points", "choose"):
        full = np.load(folder / f"{name}.npy", mmap_mode="r")
        np.save(folder / f"{name}.part.npy", full[:k])
        del full
        os.replace(folder / f"{name}.part.npy", folder / f"{name}.npy")
    for name, arr in small.items():
        np.save(folder / f"{name}.npy", arr[:k])


def noisy_depth(depth: np.ndarray, K: np.ndarray, scene_id: int, im_id: int) -> np.ndarray:
    from scenes.camera import CameraIntrinsics
    from scenes.depth_noise import DepthNoiseModel

    h, w = depth.shape
    intr = CameraIntrinsics(w, h, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    return DepthNoiseModel().apply(depth, intr, np.random.default_rng((scene_id, im_id)))
