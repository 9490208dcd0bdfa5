"""Where one object's segmentation errors lie: how far from its true outline, which class took
its pixels, and what a perfect map at the network's resolution would score.

    python -m perception.segmentation.errors --data DIR --object 037_scissors [--split test]
        [--frames 60] [--checkpoint W] [--out FILE.json [--force]]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np

from perception.segmentation import guided_filter
from scenes.outputs import refuse_overwrite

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


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m perception.segmentation.errors", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="test")
    p.add_argument("--object", required=True, help="object name, such as 037_scissors")
    p.add_argument("--frames", type=int, default=60, help="frames showing the object")
    p.add_argument("--min-pixels", type=int, default=500, help="skip frames where it is smaller")
    p.add_argument("--checkpoint", type=Path, default=None, help="default: the shipped weights")
    p.add_argument("--out", type=Path, default=None, help="also write the numbers as JSON")
    p.add_argument("--force", action="store_true", help="replace an earlier --out file")
    guided_filter.add_arguments(p)
    args = p.parse_args(argv)
    if args.out and refuse_overwrite(args.out.parent, (args.out.name,), args.force):
        return 2

    from tqdm import tqdm

    from perception.bop import BopSplit, atomic_write_json
    from perception.segmentation.data import label_map
    from perception.segmentation.mask_source import LearnedMasks

    seg = LearnedMasks.from_checkpoint(args.checkpoint, guided=guided_filter.from_arguments(args))
    names = [o["name"] for o in seg.objects]
    if args.object not in names:
        print(f"error: {args.object} is not one of the network's objects: {names}", file=sys.stderr)
        return 2
    split = BopSplit(args.data, args.split)
    class_of = {o: k + 1 for k, o in enumerate(seg.class_ids)}
    k = names.index(args.object) + 1
    fp, fn = np.zeros(BANDS, np.int64), np.zeros(BANDS, np.int64)
    took = np.zeros(len(names) + 1, np.int64)  # its pixels, by the class predicted there
    gave = np.zeros(len(names) + 1, np.int64)  # pixels it was given, by their true class
    bound = {2: np.zeros(2, np.int64), 4: np.zeros(2, np.int64)}
    frames = 0
    bar = tqdm(total=args.frames, desc=f"frames with {args.object}", unit="frame")
    for sid, iid in split.images:
        if frames >= args.frames:
            break
        if not any(class_of.get(i.obj_id) == k for i in split.instances_of(sid, iid)):
            continue
        rgb = split.rgb(sid, iid)
        truth = label_map(split, sid, iid, class_of, rgb.shape[:2])
        if (truth == k).sum() < args.min_pixels:
            continue
        pred = seg.classify(rgb, split.depth(sid, iid) if seg.needs_depth else None)[0]
        a, b = error_bands(pred == k, truth == k)
        fp, fn = fp + a, fn + b
        took += np.bincount(pred[truth == k], minlength=len(took))
        gave += np.bincount(truth[pred == k], minlength=len(gave))
        for f in bound:
            bound[f] += resolution_bound(truth == k, f)
        frames += 1
        bar.update()
    bar.close()
    if frames == 0:
        print(f"error: no frame of {args.split} shows {args.object}", file=sys.stderr)
        return 2
    tp = int(took[k])
    union = tp + int(fp.sum()) + int(fn.sum())
    others = [(names[c - 1], int(took[c] + gave[c])) for c in range(1, len(took)) if c != k]
    from_bg, to_bg = int(gave[0]) / union, int(took[0]) / union
    result = {
        "object": args.object,
        "split": args.split,
        "frames": frames,
        "checkpoint": str(seg.path),
        "iou": tp / union,
        "false_positive_share_by_distance_px": (fp / union).tolist(),
        "false_negative_share_by_distance_px": (fn / union).tolist(),
        "false_positive_share_from_background": from_bg,
        "false_negative_share_to_background": to_bg,
        "most_confused_with": sorted(others, key=lambda x: -x[1])[:3],
        "resolution_bound_iou": {f"1/{f}": int(v[0]) / int(v[1]) for f, v in bound.items()},
    }
    print(f"{args.object} on {frames} frames of {args.split}: IoU {100 * result['iou']:.1f}%")
    print("share of the union        1 px    2 px    3 px  >=4 px")
    for label, v in (("false positives", fp), ("false negatives", fn)):
        print(f"{label:<22}" + "".join(f"{100 * x / union:8.1f}" for x in v))
    confused = ", ".join(n for n, _ in result["most_confused_with"])
    print(
        f"false positives from the background {100 * from_bg:.1f}%, false negatives to it "
        f"{100 * to_bg:.1f}%; most confused with {confused}"
    )
    print(
        "a perfect map at 1/2 and 1/4 of the camera's resolution: "
        + ", ".join(f"{100 * v:.1f}%" for v in result["resolution_bound_iou"].values())
    )
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_json(args.out, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
