"""Evaluating the verified pose sources on a BOP split, through the inference API on whole frames
(verification compares the model with the image, so it needs the frame, not a crop): the
network + refiner + verification, and ICP + verification, which needs no network.

Targets are the instances at least 10% visible; one whose mask holds too few depth points, or
that the segmentation misses, is a failure (infinite error), as in `pose_evaluation`.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import torch

from perception.data.bop import BopSplit, read_models
from perception.data.crops import DEFAULT_CROP, noisy_depth
from perception.geometry import metrics
from perception.verification.models import from_bop
from perception.verification.verifier import PoseVerifier, VerifierConfig

ICP_VERIFIED = "ICP (coarse start) + verification"
MARGINS = (0.0, 0.02, 0.05, 0.1, 0.15, 0.2, 0.3, 0.35, 0.4, 0.45, 0.5, 0.6)


def verifier_config(overrides=()) -> VerifierConfig:
    """`VerifierConfig` with (field, value) overrides, each value read as its field's type."""
    fields = {f.name for f in dataclasses.fields(VerifierConfig)}
    kw = {}
    for name, value in overrides:
        if name not in fields or name in ("score", "symmetry"):
            known = ", ".join(k for k in fields if k not in ("score", "symmetry"))
            raise ValueError(f"unknown verifier setting {name!r}; known: {known}")
        kind = type(getattr(VerifierConfig(), name))
        try:
            kw[name] = value.lower() in ("1", "true", "yes") if kind is bool else kind(value)
        except ValueError:
            msg = f"verifier setting {name}={value!r}: expected {kind.__name__}"
            raise ValueError(msg) from None
    return VerifierConfig(**kw)


def _methods(cfg, estimator) -> list[str]:
    out = []
    if estimator is not None:
        name = estimator.architecture
        if estimator.refiner is not None:
            name += f" + refiner x{cfg.iterations}"
        out.append(f"{name} + verification")
    if cfg.icp:
        out.append(ICP_VERIFIED)
    return out


def _row(obj_id: int, model, R, t, inst, v=None) -> dict:
    if R is None:
        err = {"add": np.inf, "adds": np.inf, "add_s": np.inf, "re": 180.0, "te": np.inf}
    else:
        p = model.points
        err = {
            "add": metrics.add(R, t, inst.R, inst.t, p),
            "adds": metrics.adds(R, t, inst.R, inst.t, p),
            "add_s": metrics.add_or_adds(R, t, inst.R, inst.t, p, model.symmetric),
            "re": metrics.rotation_error_deg(R, inst.R),
            "te": metrics.translation_error(t, inst.t),
        }
    return {
        "obj_id": obj_id,
        **err,
        "visib_fract": inst.visib_fract,
        "invisib_surface": inst.invisib_surface,
        "confident": bool(v.confident) if v is not None else False,
        "margin": float(v.margin) if v is not None else None,
        "score": float(v.score) if v is not None else None,
    }


def _masks(segmenter, split: BopSplit, rgb, depth, K, insts) -> dict:
    """obj_id -> mask: the dataset's, or the segmentation network's."""
    if segmenter is None:
        return {i.obj_id: split.mask_visib(i) for i in insts}
    return segmenter.object_masks(rgb, depth, K)


def _frame(cfg, split: BopSplit, sid: int, iid: int):
    rgb, depth, K = split.rgb(sid, iid), split.depth(sid, iid), split.K(sid, iid)
    if cfg.depth_noise:
        depth = noisy_depth(depth, K, sid, iid)
    return rgb, depth, K


def _image(cfg, ctx: dict, sid: int, iid: int, records: dict, times: dict) -> None:
    """Every target instance of one image, under every verified method."""
    split, estimator, verifier, models = ctx["split"], ctx["est"], ctx["ver"], ctx["models"]
    insts = [
        i
        for i in split.instances_of(sid, iid)
        if i.obj_id in ctx["ids"] and i.visib_fract >= DEFAULT_CROP.min_visib_fract
    ]
    if not insts:
        return
    rgb, depth, K = _frame(cfg, split, sid, iid)
    masks = _masks(ctx["seg"], split, rgb, depth, K, insts)
    usable = {}
    for inst in insts:
        m = masks.get(inst.obj_id)
        if m is not None and (m & (depth > 0)).sum() >= DEFAULT_CROP.min_points:
            usable[inst.obj_id] = m
    methods = ctx["methods"]
    if estimator is not None:
        t0 = time.perf_counter()
        est = estimator.estimate(rgb, depth, K, usable, cfg.iterations, verify=True)
        times[methods[0]].append((time.perf_counter() - t0) / max(1, len(usable)))
        for inst in insts:
            name = models[inst.obj_id].name
            e = est.get(name)
            R, t = (e.R, e.t) if e is not None else (None, None)
            v = est.verification.get(name)
            records[methods[0]].append(_row(inst.obj_id, models[inst.obj_id], R, t, inst, v))
    if cfg.icp:
        for inst in insts:
            R = t = v = None
            if inst.obj_id in usable:
                t0 = time.perf_counter()
                name = models[inst.obj_id].name
                v = verifier.verify(name, rgb, depth, K, usable[inst.obj_id])
                times[ICP_VERIFIED].append(time.perf_counter() - t0)
                R, t = v.R, v.t
            records[ICP_VERIFIED].append(_row(inst.obj_id, models[inst.obj_id], R, t, inst, v))


def run_verified(cfg, device: torch.device) -> dict:
    """Per-instance errors (and confidence flags) of the verified methods, in the layout of
    `pose_evaluation.run_methods`."""
    from tqdm import tqdm

    split = BopSplit(cfg.data, cfg.split)
    models = read_models(cfg.data)
    # One verifier for both methods: each object's symmetries and look-up table made once.
    verifier = PoseVerifier(
        {m.name: m for m in from_bop(cfg.data).values()}, verifier_config(cfg.verifier)
    )
    estimator = None
    if cfg.checkpoint is not None:
        from perception.estimator import PoseEstimator

        estimator = PoseEstimator.from_checkpoint(cfg.checkpoint, cfg.refiner, str(device))
        estimator.use_verifier(verifier)
    objects = None
    if estimator is not None:  # those of its objects this data set holds
        objects = [o for o in estimator.objects if o["id"] in models]
    ids = [o["id"] for o in objects] if objects else sorted(models)
    seg = None
    if cfg.masks == "learned":
        from perception.segmentation.mask_source import LearnedMasks

        seg = LearnedMasks.from_checkpoint(cfg.segmentation)
    elif cfg.masks == "instances":
        from perception.segmentation.instances import InstanceMasks

        seg = InstanceMasks.for_data(cfg.data, cfg.segmentation, verifier)
    methods = _methods(cfg, estimator)
    ctx = {
        "split": split,
        "est": estimator,
        "ver": verifier,
        "models": models,
        "ids": set(ids),
        "seg": seg,
        "methods": methods,
    }
    records = {m: [] for m in methods}
    times = {m: [] for m in methods}
    images = split.images if cfg.max_images is None else split.images[: cfg.max_images]
    for sid, iid in tqdm(images, desc="verifying", unit="image", disable=not cfg.progress):
        _image(cfg, ctx, sid, iid, records, times)
    return {
        "methods": methods,
        "errors": records,
        "times": times,
        "objects": objects
        or [{"id": i, "name": models[i].name, "symmetric": models[i].symmetric} for i in ids],
        "models": {i: (models[i].diameter, models[i].symmetric) for i in ids},
        "missing": {},
        "missing_by_method": {m: {} for m in methods},
    }


def confidence_summary(rows: list[dict], threshold: float = 0.02) -> dict:
    """How often the confidence flag is right: the share flagged confident, and of those the
    share within `threshold` ADD(S); and of the ambiguous ones."""
    conf = [r for r in rows if r.get("confident")]
    amb = [r for r in rows if not r.get("confident")]

    def ok(rs: list[dict]) -> float | None:
        return 100 * float(np.mean([r["add_s"] < threshold for r in rs])) if rs else None

    margins = np.array([np.inf if r["margin"] is None else r["margin"] for r in rows])
    found = np.array([r["margin"] is not None for r in rows])
    by_margin = {}
    for m in MARGINS:  # what other confidence thresholds would give (choose on validation)
        sel = [r for r, g, f in zip(rows, margins, found, strict=True) if f and g > m]
        by_margin[f"{m:g}"] = {"confident_share": 100 * len(sel) / len(rows), "within_2cm": ok(sel)}
    return {
        "instances": len(rows),
        "confident_share": 100 * len(conf) / len(rows) if rows else None,
        "confident_within_2cm": ok(conf),
        "ambiguous_within_2cm": ok(amb),
        "by_margin": by_margin,
    }
