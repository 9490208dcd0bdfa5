"""Where one object's segmentation errors lie: how far from its true outline, which class took
its pixels, and what a perfect map at the network's resolution would score (the command is
`python -m perception.segmentation.errors`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from perception.errors import PerceptionError
from perception.segmentation import guided_settings

BANDS = 4  # distances 1, 2, 3 and 4 or more pixels


def error_bands(pred: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel counts of false positives by their distance to the true mask, and of false
    negatives by their distance to its outside, in bands of 1, 2, 3 and >= 4 pixels (L2 on the
    pixel grid, rounded: a pixel beside the outline or diagonal to it is at 1)."""
    pred, truth = pred.astype(bool), truth.astype(bool)
    outside = cv2.distanceTransform((~truth).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    inside = cv2.distanceTransform(truth.astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)

    def bands(d: np.ndarray) -> np.ndarray:
        return np.bincount(np.clip(np.rint(d).astype(int), 1, BANDS) - 1, minlength=BANDS)

    return bands(outside[pred & ~truth]), bands(inside[truth & ~pred])


def resolution_bound(truth: np.ndarray, factor: int) -> tuple[int, int]:
    """(intersection, union) of `truth` with itself seen through a map `factor` times coarser:
    the share of each coarse pixel it covers, upsampled bilinearly and cut at one half. No
    network whose logits are that coarse, upsampled the same way, can do much better."""
    h, w = truth.shape
    small = (w // factor, h // factor)
    share = cv2.resize(truth.astype(np.float32), small, interpolation=cv2.INTER_AREA)
    back = cv2.resize(share, (w, h), interpolation=cv2.INTER_LINEAR) > 0.5
    t = truth.astype(bool)
    return int((back & t).sum()), int((back | t).sum())


@dataclass(frozen=True)
class ErrorAnalysisConfig:
    data: Path
    object: str  # its name, such as 037_scissors
    split: str = "test"
    frames: int = 60  # frames showing the object
    min_pixels: int = 500  # frames where it is smaller are skipped
    checkpoint: Path | None = None  # default: the shipped weights
    guided: guided_settings.GuidedRefinement | None = guided_settings.DEFAULT
    progress: bool = True


@dataclass
class _Counts:
    """Pixel counts summed over the frames of one object (class index k)."""

    n_classes: int
    fp: np.ndarray = None
    fn: np.ndarray = None
    took: np.ndarray = None  # its pixels, by the class predicted there
    gave: np.ndarray = None  # pixels it was given, by their true class
    bound: dict = None
    frames: int = 0

    def __post_init__(self) -> None:
        self.fp, self.fn = np.zeros(BANDS, np.int64), np.zeros(BANDS, np.int64)
        self.took = np.zeros(self.n_classes, np.int64)
        self.gave = np.zeros(self.n_classes, np.int64)
        self.bound = {2: np.zeros(2, np.int64), 4: np.zeros(2, np.int64)}

    def add(self, pred: np.ndarray, truth: np.ndarray, k: int) -> None:
        a, b = error_bands(pred == k, truth == k)
        self.fp, self.fn = self.fp + a, self.fn + b
        self.took += np.bincount(pred[truth == k], minlength=len(self.took))
        self.gave += np.bincount(truth[pred == k], minlength=len(self.gave))
        for f in self.bound:
            self.bound[f] += resolution_bound(truth == k, f)
        self.frames += 1


def analyse(cfg: ErrorAnalysisConfig) -> dict:
    """The object's IoU, its errors by distance to the outline, what it is confused with, and
    the IoU a perfect map at 1/2 and 1/4 of the camera's resolution reaches."""
    from tqdm import tqdm

    from perception.data.bop import BopSplit
    from perception.segmentation.data import label_map
    from perception.segmentation.mask_source import LearnedMasks

    seg = LearnedMasks.from_checkpoint(cfg.checkpoint, guided=cfg.guided)
    names = [o["name"] for o in seg.objects]
    if cfg.object not in names:
        raise PerceptionError(f"{cfg.object} is not one of the network's objects: {names}")
    split = BopSplit(cfg.data, cfg.split)
    class_of = {o: k + 1 for k, o in enumerate(seg.class_ids)}
    k = names.index(cfg.object) + 1
    counts = _Counts(len(names) + 1)
    bar = tqdm(
        total=cfg.frames, desc=f"frames with {cfg.object}", unit="frame", disable=not cfg.progress
    )
    for sid, iid in split.images:
        if counts.frames >= cfg.frames:
            break
        if not any(class_of.get(i.obj_id) == k for i in split.instances_of(sid, iid)):
            continue
        rgb = split.rgb(sid, iid)
        truth = label_map(split, sid, iid, class_of, rgb.shape[:2])
        if (truth == k).sum() < cfg.min_pixels:
            continue
        counts.add(
            seg.classify(rgb, split.depth(sid, iid) if seg.needs_depth else None)[0], truth, k
        )
        bar.update()
    bar.close()
    if counts.frames == 0:
        raise PerceptionError(f"no frame of {cfg.split} shows {cfg.object}")
    return _result(cfg, counts, k, names, str(seg.path))


def _result(cfg: ErrorAnalysisConfig, c: _Counts, k: int, names: list[str], path: str) -> dict:
    tp = int(c.took[k])
    union = tp + int(c.fp.sum()) + int(c.fn.sum())
    others = [(names[j - 1], int(c.took[j] + c.gave[j])) for j in range(1, len(c.took)) if j != k]
    return {
        "object": cfg.object,
        "split": cfg.split,
        "frames": c.frames,
        "checkpoint": path,
        "iou": tp / union,
        "false_positive_share_by_distance_px": (c.fp / union).tolist(),
        "false_negative_share_by_distance_px": (c.fn / union).tolist(),
        "false_positive_share_from_background": int(c.gave[0]) / union,
        "false_negative_share_to_background": int(c.took[0]) / union,
        "most_confused_with": sorted(others, key=lambda x: -x[1])[:3],
        "resolution_bound_iou": {f"1/{f}": int(v[0]) / int(v[1]) for f, v in c.bound.items()},
    }


def describe(r: dict) -> str:
    """The result as the command prints it."""
    fp, fn = r["false_positive_share_by_distance_px"], r["false_negative_share_by_distance_px"]
    lines = [
        f"{r['object']} on {r['frames']} frames of {r['split']}: IoU {100 * r['iou']:.1f}%",
        "share of the union        1 px    2 px    3 px  >=4 px",
    ]
    for label, v in (("false positives", fp), ("false negatives", fn)):
        lines.append(f"{label:<22}" + "".join(f"{100 * x:8.1f}" for x in v))
    confused = ", ".join(n for n, _ in r["most_confused_with"])
    from_bg = 100 * r["false_positive_share_from_background"]
    to_bg = 100 * r["false_negative_share_to_background"]
    lines.append(
        f"false positives from the background {from_bg:.1f}%, false negatives to it "
        f"{to_bg:.1f}%; most confused with {confused}"
    )
    lines.append(
        "a perfect map at 1/2 and 1/4 of the camera's resolution: "
        + ", ".join(f"{100 * v:.1f}%" for v in r["resolution_bound_iou"].values())
    )
    return "\n".join(lines)
