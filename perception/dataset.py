"""A torch Dataset over a BOP split: one sample per visible object instance.

Each instance is cropped by its visible box, resized to a fixed square crop so
that samples batch, and gives up to `cache_points` back-projected points inside
its mask with the index of their pixel in the crop. Crops and points are decoded
once into memory-mapped arrays (`CropCache`), because decoding PNGs would
otherwise bound training on this CPU. Augmentation (colour, translation, depth
noise, occluders) happens per sample, seeded by (seed, epoch, index).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from perception import checkpoint
from perception.bop import BopInstance, BopModel, BopSplit, read_models

IMAGENET_MEAN = np.array([0.485, 0.456, 0.406], np.float32)
IMAGENET_STD = np.array([0.229, 0.224, 0.225], np.float32)


@dataclass(frozen=True)
class CropConfig:
    crop: int = 96  # side of the square crop, pixels (a multiple of 8)
    margin: float = 0.1  # the visible box grows by this share on each side
    cache_points: int = 1000  # points kept per instance, drawn uniformly from the mask
    min_points: int = 50  # instances with fewer valid depth pixels are not samples
    min_visib_fract: float = 0.1


@dataclass(frozen=True)
class Augmentation:
    colour: float = 0.25  # brightness / contrast / per-channel gain jitter
    translation: float = 0.02  # metres, uniform per axis, added to cloud and target alike
    depth_noise: float = 0.002  # metres, std. dev. along the viewing ray
    occluder: float = 0.3  # probability of an occluding rectangle over part of the crop

    @classmethod
    def none(cls) -> Augmentation:
        return cls(colour=0.0, translation=0.0, depth_noise=0.0, occluder=0.0)


DEFAULT_CROP = CropConfig()
DEFAULT_AUGMENTATION = Augmentation()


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
    vs, us = np.nonzero(mask & (depth > 0))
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

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.meta = json.loads((self.folder / "meta.json").read_text())
        self.arrays = {k: np.load(self.folder / f"{k}.npy", mmap_mode="r") for k in self.FILES}

    def __len__(self) -> int:
        return len(self.arrays["count"])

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
        }
        if depth_noise:  # only when on, so that existing clean caches keep their names
            ident["depth_noise"] = True
        ident = json.dumps(ident, sort_keys=True)
        return hashlib.sha256(ident.encode()).hexdigest()[:16]

    @classmethod
    def build(
        cls,
        split: BopSplit,
        cfg: CropConfig,
        cache_root: Path | None = None,
        progress: bool = True,
        predict: Callable[[np.ndarray, np.ndarray], dict[int, np.ndarray]] | None = None,
        masks: str = "oracle",
        depth_noise: bool = False,
    ) -> CropCache:
        """`predict` ((RGB, depth) -> obj_id -> mask) replaces the true masks, named by `masks`
        (which must then name the predictor's weights too);
        `depth_noise` passes every depth image through the sensor noise model first,
        seeded by its (scene, image) ids."""
        cache_root = Path(cache_root) if cache_root else split.root / "cache"
        folder = cache_root / f"{split.split}_{cls.key(split, cfg, masks, depth_noise)}"
        if (folder / "meta.json").exists():
            return cls(folder)
        from tqdm import tqdm

        usable = [
            i for i in split.instances if i.visib_fract < 0 or i.visib_fract >= cfg.min_visib_fract
        ]
        by_image: dict[tuple[int, int], list[BopInstance]] = {}
        for inst in usable:
            by_image.setdefault((inst.scene_id, inst.im_id), []).append(inst)
        n, c = len(usable), cfg.cache_points
        tmp = folder.with_name(folder.name + f".tmp{os.getpid()}")
        shutil.rmtree(tmp, ignore_errors=True)
        tmp.mkdir(parents=True)
        mm = {
            "rgb": np.lib.format.open_memmap(
                tmp / "rgb.npy", "w+", np.uint8, (n, cfg.crop, cfg.crop, 3)
            ),
            "points": np.lib.format.open_memmap(tmp / "points.npy", "w+", np.float32, (n, c, 3)),
            "choose": np.lib.format.open_memmap(tmp / "choose.npy", "w+", np.int32, (n, c)),
        }
        count = np.zeros(n, np.int32)
        obj_id = np.zeros(n, np.int32)
        pose = np.zeros((n, 3, 4), np.float64)
        visib = np.zeros(n, np.float32)
        rng = np.random.default_rng(0)
        k = 0
        for (sid, iid), insts in tqdm(
            sorted(by_image.items()),
            desc=f"decoding {split.split}",
            unit="image",
            disable=not progress,
        ):
            rgb, depth, K = split.rgb(sid, iid), split.depth(sid, iid), split.K(sid, iid)
            if depth_noise:
                depth = _noisy_depth(depth, K, sid, iid)
            predicted = predict(rgb, depth) if predict is not None else None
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
                mm["rgb"][k] = crop
                mm["points"][k, :m] = pts
                mm["choose"][k, :m] = choose
                count[k], obj_id[k], visib[k] = m, inst.obj_id, inst.visib_fract
                pose[k] = np.hstack([inst.R, inst.t[:, None]])
                k += 1
        for a in mm.values():
            a.flush()
        del mm
        # Trim to the instances kept: rewrite the small arrays, truncate the big ones by view.
        for name in ("rgb", "points", "choose"):
            full = np.load(tmp / f"{name}.npy", mmap_mode="r")
            np.save(tmp / f"{name}.part.npy", full[:k])
            del full
            os.replace(tmp / f"{name}.part.npy", tmp / f"{name}.npy")
        for name, arr in (
            ("count", count),
            ("obj_id", obj_id),
            ("pose", pose),
            ("visib_fract", visib),
        ):
            np.save(tmp / f"{name}.npy", arr[:k])
        (tmp / "meta.json").write_text(
            json.dumps(
                {"crop": asdict(cfg), "instances": k, "root": str(split.root), "split": split.split}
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


def _noisy_depth(depth: np.ndarray, K: np.ndarray, scene_id: int, im_id: int) -> np.ndarray:
    from scenes.camera import CameraIntrinsics
    from scenes.depth_noise import DepthNoiseModel

    h, w = depth.shape
    intr = CameraIntrinsics(w, h, float(K[0, 0]), float(K[1, 1]), float(K[0, 2]), float(K[1, 2]))
    return DepthNoiseModel().apply(depth, intr, np.random.default_rng((scene_id, im_id)))


class PoseDataset(Dataset):
    """Samples for W-PoseNet, DenseFusion and the refiner.

    `objects` fixes the class index of each BOP obj_id (the network's output head);
    instances of other objects are left out.
    """

    def __init__(
        self,
        root: Path,
        split: str,
        objects: list[int],
        cfg: CropConfig = DEFAULT_CROP,
        n_points: int = 500,
        n_model_points: int = 500,
        augmentation: Augmentation = DEFAULT_AUGMENTATION,
        seed: int = 0,
        cache_root: Path | None = None,
        progress: bool = True,
        masks: str = "oracle",
        segmentation: Path | None = None,
        depth_noise: bool = False,
    ):
        """`masks`: "oracle" (the dataset's masks) or "learned" (the segmentation network's,
        from `segmentation` or the shipped weights); `depth_noise`: the sensor noise model
        applied to the split's clean depth (for evaluation)."""
        self.split = BopSplit(root, split)
        self.models: dict[int, BopModel] = read_models(root)
        missing = [o for o in objects if o not in self.models]
        if missing:
            raise ValueError(f"objects {missing} have no model in {root}/models")
        self.objects = list(objects)
        self.class_of = {o: k for k, o in enumerate(self.objects)}
        predict = None
        if masks == "learned":
            from perception.segmentation.mask_source import LearnedMasks

            seg = LearnedMasks.from_checkpoint(segmentation)
            # new weights, or the same read another way: a new cache
            masks = f"learned-{checkpoint.digest(seg.path)}-{seg.pipeline}"

            def predict(rgb, depth):
                return {i: d.mask for i, d in seg.detect(rgb, depth).found.items()}

        elif masks != "oracle":
            raise ValueError(f"masks must be 'oracle' or 'learned', got {masks!r}")
        self.cache = CropCache.build(
            self.split, cfg, cache_root, progress, predict, masks, depth_noise
        )
        obj_ids = np.asarray(self.cache.arrays["obj_id"])
        self.indices = np.nonzero(np.isin(obj_ids, self.objects))[0]
        self.cfg, self.n_points, self.n_model_points = cfg, n_points, n_model_points
        self.aug, self.seed, self.epoch = augmentation, seed, 0

    def __len__(self) -> int:
        return len(self.indices)

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        k = int(self.indices[i])
        a = self.cache.arrays
        rng = np.random.default_rng((self.seed, self.epoch, k))
        crop = np.array(a["rgb"][k], dtype=np.float32) / 255.0
        count = int(a["count"][k])
        pts, choose = np.array(a["points"][k, :count]), np.array(a["choose"][k, :count])
        pose = np.asarray(a["pose"][k])
        R, t = pose[:, :3].astype(np.float32), pose[:, 3].astype(np.float32)
        obj_id = int(a["obj_id"][k])
        model = self.models[obj_id]
        c = self.cfg.crop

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
        }
