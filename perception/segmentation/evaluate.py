"""Evaluate the segmentation network on a BOP split: per-class IoU, mean IoU, IoU of the objects
visible over more than half of their surface, and how often its masks still give a good pose.

    python -m perception.segmentation.evaluate --data DIR --split test [--checkpoint C] [--out DIR]

The pose check runs point-to-plane ICP (or a pose estimator, with --pose-checkpoint) on each
object's points under the predicted mask and under the true mask, and reports the share
under 2 cm ADD-S for both.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch

from perception import metrics
from perception.bop import BopSplit, read_models
from perception.icp import PointToPlaneIcp
from perception.segmentation import guided_filter
from perception.segmentation.data import label_map
from perception.segmentation.mask_source import LearnedMasks
from perception.segmentation.postprocess import instances_from_labels
from perception.segmentation.train import iou_from_confusion
from scenes.outputs import refuse_overwrite

OUTPUTS = ("segmentation.md", "segmentation.json", "segmentation_iou.png")


def _pose_error(points: np.ndarray, icp: PointToPlaneIcp, R, t, model_pts) -> float:
    if len(points) < 50:
        return float("inf")
    pts = points[np.random.default_rng(0).permutation(len(points))[:400]]
    res = icp.from_coarse(pts)
    return metrics.adds(res.R, res.t, R, t, model_pts)


def evaluate(
    data: Path,
    split: str,
    checkpoint: Path | None,
    pose_check: int,
    progress: bool = True,
    guided: guided_filter.GuidedRefinement | None = guided_filter.DEFAULT,
) -> dict:
    seg = LearnedMasks.from_checkpoint(checkpoint, guided=guided)
    bop = BopSplit(data, split)
    models = read_models(data)
    class_of = {i: k + 1 for k, i in enumerate(seg.class_ids)}
    n = len(seg.class_ids) + 1
    conf = np.zeros((n, n), np.int64)
    conf_masks = np.zeros((n, n), np.int64)  # of the post-processed masks the estimator gets
    per_instance = []
    poses = []
    times = []
    icps = {i: PointToPlaneIcp(m.points, m.normals) for i, m in models.items()}
    from tqdm import tqdm

    for k, (sid, iid) in enumerate(
        tqdm(bop.images, desc=f"segmenting {split}", unit="image", disable=not progress)
    ):
        rgb, depth, K = bop.rgb(sid, iid), bop.depth(sid, iid), bop.K(sid, iid)
        t0 = time.perf_counter()
        pred, confidence = seg.classify(rgb, depth)
        det = instances_from_labels(pred, confidence, seg.class_ids, seg.min_pixels)
        times.append(time.perf_counter() - t0)
        truth = label_map(bop, sid, iid, class_of, rgb.shape[:2])
        final = np.zeros_like(pred)
        for obj_id, d in det.found.items():
            final[d.mask] = class_of[obj_id]
        idx = truth.reshape(-1).astype(np.int64) * n + pred.reshape(-1)
        conf += np.bincount(idx, minlength=n * n).reshape(n, n)
        idx = truth.reshape(-1).astype(np.int64) * n + final.reshape(-1)
        conf_masks += np.bincount(idx, minlength=n * n).reshape(n, n)
        for inst in bop.instances_of(sid, iid):
            if inst.obj_id not in class_of:
                continue
            c = class_of[inst.obj_id]
            gt = bop.mask_visib(inst)
            pm, fm = pred == c, final == c
            union, union_f = (gt | pm).sum(), (gt | fm).sum()
            per_instance.append(
                {
                    "obj_id": inst.obj_id,
                    "visib_fract": inst.visib_fract,
                    "iou": float((gt & pm).sum() / union) if union else 1.0,
                    "iou_masks": float((gt & fm).sum() / union_f) if union_f else 1.0,
                }
            )
            if k < pose_check and inst.visib_fract >= 0.1:
                pts_all = _backproject(depth, K)
                learned = det.found.get(inst.obj_id)
                m = models[inst.obj_id]
                e_pred = (
                    _pose_error(
                        pts_all[learned.mask & (depth > 0)],
                        icps[inst.obj_id],
                        inst.R,
                        inst.t,
                        m.points,
                    )
                    if learned
                    else float("inf")
                )
                e_true = _pose_error(
                    pts_all[gt & (depth > 0)], icps[inst.obj_id], inst.R, inst.t, m.points
                )
                poses.append({"obj_id": inst.obj_id, "learned": e_pred, "oracle": e_true})
    names = {o["id"]: o["name"] for o in seg.objects}

    def summary(conf: np.ndarray, key: str) -> tuple[np.ndarray, dict, dict]:
        iou = iou_from_confusion(conf)
        per_class = {names[i]: float(iou[class_of[i]]) for i in seg.class_ids}
        visible = {}
        for i in seg.class_ids:
            vals = [r[key] for r in per_instance if r["obj_id"] == i and r["visib_fract"] > 0.5]
            if vals:
                visible[names[i]] = float(np.mean(vals))
        return iou, per_class, visible

    iou, per_class, visible = summary(conf, "iou")
    iou_m, per_class_m, visible_m = summary(conf_masks, "iou_masks")
    out = {
        "images": len(bop.images),
        "mask_pipeline": seg.pipeline,
        "miou": float(np.nanmean(iou[1:])),
        "background_iou": float(iou[0]),
        "per_class_iou": per_class,
        "mean_iou_of_objects_over_half_visible": visible,
        "min_iou_of_objects_over_half_visible": min(visible.values()) if visible else None,
        # The same of the instance masks after post-processing (largest region per class,
        # small or unsure regions dropped): what the pose estimator is given.
        "masks": {
            "miou": float(np.nanmean(iou_m[1:])),
            "per_class_iou": per_class_m,
            "mean_iou_of_objects_over_half_visible": visible_m,
            "min_iou_of_objects_over_half_visible": min(visible_m.values()) if visible_m else None,
        },
        "ms_per_frame": 1000 * float(np.median(times)),
    }
    if poses:
        out["pose_under_2cm"] = {
            "learned_masks": 100 * float(np.mean([p["learned"] < 0.02 for p in poses])),
            "oracle_masks": 100 * float(np.mean([p["oracle"] < 0.02 for p in poses])),
            "instances": len(poses),
            "estimator": "ICP (coarse start), ADD-S",
        }
    return out


def _backproject(depth: np.ndarray, K: np.ndarray) -> np.ndarray:
    v, u = np.indices(depth.shape)
    z = depth.astype(np.float64)
    return np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], -1)


def markdown(r: dict, title: str) -> str:
    lines = [
        f"# {title}",
        "",
        f"Mean IoU over the objects: **{100 * r['miou']:.1f}%** "
        f"(background {100 * r['background_iou']:.1f}%), {r['images']} images, "
        f"{r['ms_per_frame']:.0f} ms per frame, mask pipeline `{r['mask_pipeline']}` ('raw': "
        "outlines not refined by the guided filter). Of the instance masks after post-processing "
        f"(what the pose estimator is given): **{100 * r['masks']['miou']:.1f}%**.",
        "",
        "| object | IoU (%) | IoU when > 50% visible (%) | masks: IoU (%) | masks: when > 50% "
        "visible (%) |",
        "|---|---:|---:|---:|---:|",
    ]

    def pct(v: float | None) -> str:
        return "" if v is None else f"{100 * v:.1f}"

    m = r["masks"]
    for name, v in r["per_class_iou"].items():
        vis = r["mean_iou_of_objects_over_half_visible"].get(name)
        vis_m = m["mean_iou_of_objects_over_half_visible"].get(name)
        lines.append(
            f"| {name} | {pct(v)} | {pct(vis)} | {pct(m['per_class_iou'][name])} | {pct(vis_m)} |"
        )
    if "pose_under_2cm" in r:
        p = r["pose_under_2cm"]
        lines += [
            "",
            f"Objects whose mask gives a pose under 2 cm ({p['estimator']}, "
            f"{p['instances']} instances): learned masks {p['learned_masks']:.1f}%, "
            f"oracle masks {p['oracle_masks']:.1f}%.",
        ]
    return "\n".join(lines) + "\n"


def plot(r: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(r["per_class_iou"])
    fig, ax = plt.subplots(figsize=(11, 4))
    ax.bar(range(len(names)), [100 * r["per_class_iou"][n] for n in names])
    ax.axhline(100 * r["miou"], color="k", lw=1, ls="--", label=f"mean {100 * r['miou']:.1f}%")
    ax.set_xticks(range(len(names)), names, rotation=60, ha="right", fontsize=8)
    ax.set(ylabel="IoU (%)", ylim=(0, 100))
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m perception.segmentation.evaluate", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="test")
    p.add_argument("--checkpoint", type=Path, help="default: the shipped weights")
    p.add_argument(
        "--pose-check",
        type=int,
        default=100,
        help="images on which to compare poses from learned and true masks",
    )
    p.add_argument("--out", type=Path, default=Path("eval_segmentation"))
    p.add_argument("--force", action="store_true")
    guided_filter.add_arguments(p)
    args = p.parse_args(argv)
    guided = guided_filter.from_arguments(args)
    if refuse_overwrite(args.out, OUTPUTS, args.force):
        return 2
    torch.set_flush_denormal(True)
    torch.set_num_threads(2)
    r = evaluate(args.data, args.split, args.checkpoint, args.pose_check, guided=guided)
    r["command"] = " ".join(sys.argv)
    args.out.mkdir(parents=True, exist_ok=True)
    md = markdown(r, f"Segmentation on {args.data}/{args.split}")
    (args.out / "segmentation.md").write_text(md)
    (args.out / "segmentation.json").write_text(json.dumps(r, indent=1))
    plot(r, args.out / "segmentation_iou.png")
    print(md)
    return 0


if __name__ == "__main__":
    sys.exit(main())
