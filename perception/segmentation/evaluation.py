"""Evaluating the segmentation network on a BOP split: per-class IoU, mean IoU, IoU of the
objects visible over more than half of their surface, and how often its masks still give a good
pose (the command is `python -m perception.segmentation.evaluate`).

The pose check runs point-to-plane ICP (or a pose estimator, with --pose-checkpoint) on each
object's points under the predicted mask and under the true mask, and reports the share
under 2 cm ADD-S for both.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from perception.data.bop import BopSplit, read_models
from perception.geometry import metrics
from perception.geometry.icp import PointToPlaneIcp
from perception.segmentation import guided_settings
from perception.segmentation.data import label_map
from perception.segmentation.mask_source import LearnedMasks
from perception.segmentation.postprocess import instances_from_labels
from perception.segmentation.training import iou_from_confusion
from perception.shipped import SEGMENTATION_APPEARANCE

OUTPUTS = ("segmentation.md", "segmentation.json", "segmentation_iou.png")


def _pose_error(points: np.ndarray, icp: PointToPlaneIcp, R, t, model_pts) -> float:
    if len(points) < 50:
        return float("inf")
    pts = points[np.random.default_rng(0).permutation(len(points))[:400]]
    res = icp.from_coarse(pts)
    return metrics.adds(res.R, res.t, R, t, model_pts)


@dataclass(frozen=True)
class SegEvalConfig:
    data: Path
    split: str = "test"
    checkpoint: Path | None = None  # default: the shipped weights
    pose_check: int = 100  # images on which poses from learned and true masks are compared
    guided: guided_settings.GuidedRefinement | None = guided_settings.DEFAULT
    progress: bool = True
    # "learned": the network's classes; "instances": its foreground named by the data set's
    # models (`perception.segmentation.instances`)
    masks: str = "learned"
    # instances: the network whose foreground names the other regions (None: `checkpoint`)
    foreground: Path | None = SEGMENTATION_APPEARANCE


class _Tally:
    """Confusion matrices of the class maps and of the post-processed masks, per-instance IoU,
    and the pose check, summed over the images."""

    def __init__(self, seg: LearnedMasks, models: dict, instances=None):
        self.seg, self.models, self.instances = seg, models, instances
        self.class_of = {i: k + 1 for k, i in enumerate(seg.class_ids)}
        n = len(seg.class_ids) + 1
        self.n = n
        self.conf = np.zeros((n, n), np.int64)
        self.conf_masks = np.zeros((n, n), np.int64)  # of what the pose estimator gets
        self.per_instance: list[dict] = []
        self.poses: list[dict] = []
        self.times: list[float] = []
        self.icps = {i: PointToPlaneIcp(m.points, m.normals) for i, m in models.items()}

    def _confuse(self, truth: np.ndarray, labels: np.ndarray) -> np.ndarray:
        idx = truth.reshape(-1).astype(np.int64) * self.n + labels.reshape(-1)
        return np.bincount(idx, minlength=self.n * self.n).reshape(self.n, self.n)

    def image(self, bop: BopSplit, sid: int, iid: int, pose_check: bool) -> None:
        rgb, depth, K = bop.rgb(sid, iid), bop.depth(sid, iid), bop.K(sid, iid)
        t0 = time.perf_counter()
        if self.instances is None:
            pred, confidence = self.seg.classify(rgb, depth)
            det = instances_from_labels(pred, confidence, self.seg.class_ids, self.seg.min_pixels)
            found = {obj_id: d.mask for obj_id, d in det.found.items()}
        else:
            found = self.instances.object_masks(rgb, depth, K)
        self.times.append(time.perf_counter() - t0)
        truth = label_map(bop, sid, iid, self.class_of, rgb.shape[:2])
        final = np.zeros(rgb.shape[:2], np.uint8)
        for obj_id, mask in found.items():
            final[mask] = self.class_of[obj_id]
        if self.instances is not None:
            pred = final  # named masks: no class map of their own
        self.conf += self._confuse(truth, pred)
        self.conf_masks += self._confuse(truth, final)
        for inst in bop.instances_of(sid, iid):
            if inst.obj_id not in self.class_of:
                continue
            c, gt = self.class_of[inst.obj_id], bop.mask_visib(inst)
            pm, fm = pred == c, final == c
            union, union_f = (gt | pm).sum(), (gt | fm).sum()
            self.per_instance.append(
                {
                    "obj_id": inst.obj_id,
                    "visib_fract": inst.visib_fract,
                    "iou": float((gt & pm).sum() / union) if union else 1.0,
                    "iou_masks": float((gt & fm).sum() / union_f) if union_f else 1.0,
                }
            )
            if pose_check and inst.visib_fract >= 0.1:
                self._pose(inst, gt, found.get(inst.obj_id), depth, K)

    def _pose(self, inst, gt: np.ndarray, learned, depth: np.ndarray, K: np.ndarray) -> None:
        """`learned`: the predicted mask, None when the object was not found."""
        pts_all = _backproject(depth, K)
        icp, pts = self.icps[inst.obj_id], self.models[inst.obj_id].points
        e_pred = float("inf")
        if learned is not None:
            e_pred = _pose_error(pts_all[learned & (depth > 0)], icp, inst.R, inst.t, pts)
        e_true = _pose_error(pts_all[gt & (depth > 0)], icp, inst.R, inst.t, pts)
        self.poses.append({"obj_id": inst.obj_id, "learned": e_pred, "oracle": e_true})

    def summary(self, conf: np.ndarray, key: str) -> tuple[np.ndarray, dict, dict]:
        names = {o["id"]: o["name"] for o in self.seg.objects}
        iou = iou_from_confusion(conf)
        per_class = {names[i]: float(iou[self.class_of[i]]) for i in self.seg.class_ids}
        visible = {}
        for i in self.seg.class_ids:
            vals = [
                r[key] for r in self.per_instance if r["obj_id"] == i and r["visib_fract"] > 0.5
            ]
            if vals:
                visible[names[i]] = float(np.mean(vals))
        return iou, per_class, visible


def evaluate(cfg: SegEvalConfig) -> dict:
    """Mean and per-class IoU of the class maps and of the post-processed masks, IoU of the
    objects more than half visible, ms per frame, and the pose check."""
    seg = LearnedMasks.from_checkpoint(cfg.checkpoint, guided=cfg.guided)
    bop = BopSplit(cfg.data, cfg.split)
    instances = None
    if cfg.masks == "instances":
        from perception.segmentation.instances import InstanceMasks

        instances = InstanceMasks.for_data(cfg.data, seg, foreground=cfg.foreground)
    elif cfg.masks != "learned":
        raise ValueError(f"masks must be 'learned' or 'instances', got {cfg.masks!r}")
    tally = _Tally(seg, read_models(cfg.data), instances)
    from tqdm import tqdm

    images = tqdm(
        bop.images, desc=f"segmenting {cfg.split}", unit="image", disable=not cfg.progress
    )
    for k, (sid, iid) in enumerate(images):
        tally.image(bop, sid, iid, k < cfg.pose_check)
    iou, per_class, visible = tally.summary(tally.conf, "iou")
    iou_m, per_class_m, visible_m = tally.summary(tally.conf_masks, "iou_masks")
    present = {i.obj_id for i in bop.instances}
    present_iou = [per_class_m[o["name"]] for o in seg.objects if o["id"] in present]
    out = {
        "images": len(bop.images),
        "masks_from": cfg.masks,
        "mask_pipeline": seg.pipeline,
        # over the objects the split holds: a class the split lacks counts above only when
        # something was wrongly given it
        "miou_present": float(np.nanmean(present_iou)) if present_iou else None,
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
        "ms_per_frame": 1000 * float(np.median(tally.times)),
    }
    out["by_visible_fraction"] = by_visible_fraction(tally.per_instance)
    out["masks"]["mean_over_objects_half_visible"] = (
        float(np.mean(list(visible_m.values()))) if visible_m else None
    )
    if tally.poses:
        poses = tally.poses
        out["pose_under_2cm"] = {
            "learned_masks": 100 * float(np.mean([p["learned"] < 0.02 for p in poses])),
            "oracle_masks": 100 * float(np.mean([p["oracle"] < 0.02 for p in poses])),
            "instances": len(poses),
            "estimator": "ICP (coarse start), ADD-S",
        }
    return out


def by_visible_fraction(per_instance: list[dict], step: float = 0.1) -> list[dict]:
    """Instance IoU of the class maps and of the post-processed masks, mean per bin of BOP's
    visible fraction (the share of an object's unoccluded mask seen)."""
    vis = np.array([r["visib_fract"] for r in per_instance])
    out = []
    for lo in np.arange(0.0, 1.0, step):
        hi = lo + step
        sel = [
            r
            for r, v in zip(per_instance, vis, strict=True)
            if lo <= v < hi or (hi > 0.999 and v >= 1.0)
        ]
        out.append(
            {
                "bin": f"{lo:.1f}-{hi:.1f}",
                "n": len(sel),
                "iou": float(np.mean([r["iou"] for r in sel])) if sel else None,
                "iou_masks": float(np.mean([r["iou_masks"] for r in sel])) if sel else None,
            }
        )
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
        "outlines not refined by the guided filter), masks from "
        f"`{r.get('masks_from', 'learned')}`. Of the instance masks after post-processing "
        f"(what the pose estimator is given): **{100 * r['masks']['miou']:.1f}%**"
        + (
            f"; over the objects the split holds: **{100 * r['miou_present']:.1f}%**."
            if r.get("miou_present") is not None
            else "."
        ),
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
    if "by_visible_fraction" in r:
        half = m.get("mean_over_objects_half_visible")
        lines += [
            "",
            "Instance IoU by visible fraction (BOP's visib_fract), mean per bin; of the masks, "
            "the mean over objects more than half visible: "
            + ("-" if half is None else f"**{100 * half:.1f}%**")
            + ".",
            "",
            "| visible fraction | instances | IoU (%) | masks: IoU (%) |",
            "|---|---:|---:|---:|",
        ]
        for b in r["by_visible_fraction"]:
            lines.append(f"| {b['bin']} | {b['n']} | {pct(b['iou'])} | {pct(b['iou_masks'])} |")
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


def write_outputs(r: dict, out: Path, title: str) -> str:
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(r, title)
    (out / "segmentation.md").write_text(md)
    (out / "segmentation.json").write_text(json.dumps(r, indent=1))
    plot(r, out / "segmentation_iou.png")
    return md
