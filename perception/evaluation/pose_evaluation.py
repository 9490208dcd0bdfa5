"""Evaluating pose estimators on a BOP split the way the paper measures: YCB-Video AUCs and more
(the command is `python -m perception.evaluate`).

Per object and overall: ADD-S AUC and ADD(S) AUC (thresholds 0 to 10 cm), the share
under 2 cm, ADD(S) under 10% of the diameter (LineMOD), rotation and translation errors,
accuracy against the invisible-surface percentage, and inference time per object.
Targets are the instances at least 10% visible; one too sparse to estimate counts as a
failure (infinite error). Writes results.md, results.json and PNG plots.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader

from perception.data.bop import object_entries, read_models
from perception.data.crops import CropConfig
from perception.data.images import IMAGENET_MEAN, IMAGENET_STD
from perception.data.pose_dataset import EVALUATION, PoseDataset
from perception.errors import PerceptionError
from perception.geometry import metrics
from perception.geometry.icp import PointToPlaneIcp
from perception.nn import checkpoint, predict, registry

OUTPUTS = (
    "results.md",
    "results.json",
    "instances.jsonl",
    "auc_curves.png",
    "per_object.png",
    "occlusion.png",
)
ICP_COARSE = "ICP (coarse start)"


@dataclass(frozen=True)
class EvalConfig:
    """What to evaluate on which data: the network (optional), its refiner, the ICP methods."""

    data: Path
    split: str = "test"
    checkpoint: Path | None = None  # W-PoseNet or DenseFusion; None: ICP alone
    refiner: Path | None = None
    iterations: int = 2  # refiner iterations
    icp: bool = (
        False  # ICP from the network's pose, and (unless coarse_icp=False) from coarse starts
    )
    coarse_icp: bool | None = None
    max_instances: int | None = None
    masks: str = "oracle"  # or "learned": the segmentation network's masks
    segmentation: Path | None = None  # its weights (default: shipped)
    depth_noise: bool = False
    cache: Path | None = None
    progress: bool = True
    verify: bool = False  # add each method followed by verification (whole frames)
    max_images: int | None = None  # verified methods: the first images only
    # Verifier settings other than the defaults, (field, value) pairs of `VerifierConfig`.
    verifier: tuple[tuple[str, str], ...] = ()
    # The models the network was trained on (a BOP data root; None: the embedded object set):
    # its poses are of their frames, carried over to the data's models where those differ.
    trained_models: Path | None = None
    # The networks' colour input, a diagnostic of what they rest on: "as-is", "grey" (its
    # luminance), or "none" (one flat colour, the normalisation's mean: geometry alone).
    colour: str = "as-is"

    @property
    def with_coarse_icp(self) -> bool:
        return self.icp if self.coarse_icp is None else self.coarse_icp


@dataclass
class _Networks:
    """The estimator and refiner under evaluation and the method names they give."""

    net: torch.nn.Module | None
    ref: torch.nn.Module | None
    objects: list[dict]
    crop: int
    n_points: int
    name: str | None = None

    def methods(self, cfg: EvalConfig) -> list[str]:
        out = []
        if self.net is not None:
            out.append(self.name)
            if self.ref is not None:
                out.append(f"{self.name} + refiner x{cfg.iterations}")
            if cfg.icp:
                out.append(f"{self.name} + ICP")
        if cfg.with_coarse_icp:
            out.append(ICP_COARSE)
        return out


COLOUR_INPUTS = ("as-is", "grey", "none")
_LUMA = (0.299, 0.587, 0.114)


def colour_input(rgb: torch.Tensor, kind: str) -> torch.Tensor:
    """A batch of normalised crops (B, 3, H, W) as the `kind` of colour input: as they are,
    their luminance in every channel, or none (zeros: the normalisation's mean colour)."""
    if kind == "as-is":
        return rgb
    if kind == "none":
        return torch.zeros_like(rgb)
    if kind != "grey":
        known = ", ".join(COLOUR_INPUTS)
        raise PerceptionError(f"colour input must be one of {known}, got {kind!r}")
    mean = torch.tensor(IMAGENET_MEAN, dtype=rgb.dtype).view(1, 3, 1, 1)
    std = torch.tensor(IMAGENET_STD, dtype=rgb.dtype).view(1, 3, 1, 1)
    luma = ((rgb * std + mean) * torch.tensor(_LUMA, dtype=rgb.dtype).view(1, 3, 1, 1)).sum(1)
    return (luma[:, None] - mean) / std


def _networks(cfg: EvalConfig, device: torch.device) -> _Networks:
    if cfg.checkpoint is None:
        return _Networks(None, None, object_entries(cfg.data), 96, 500)
    net, ckpt = registry.load(cfg.checkpoint, registry.ESTIMATORS, device)
    ref = None
    if cfg.refiner is not None:
        ref, rc = registry.load(cfg.refiner, "refiner", device)
        checkpoint.check_same_objects(rc, ckpt, "the refiner and the estimator")
    train = ckpt["train"]
    return _Networks(
        net, ref, ckpt["objects"], train["crop"], train["points"], ckpt["architecture"]
    )


def _mask_source(cfg: EvalConfig):
    if cfg.masks == "oracle":
        return None
    if cfg.masks == "instances":
        from perception.segmentation.instances import InstanceMasks

        return InstanceMasks.for_data(cfg.data, cfg.segmentation)
    if cfg.masks != "learned":
        raise PerceptionError(
            f"masks must be 'oracle', 'learned' or 'instances', got {cfg.masks!r}"
        )
    from perception.segmentation.mask_source import LearnedMasks

    return LearnedMasks.from_checkpoint(cfg.segmentation)


def model_frames(objects: list[dict], models: dict, trained: Path | None) -> dict:
    """obj_id -> FrameAlignment for each of the network's objects whose model in the data set
    lies in another frame than the model the network was trained on."""
    from perception.geometry.model_frames import frame_between

    if trained is None:
        from scenes.objects.object_set import ObjectSet

        embedded = ObjectSet.embedded()
        reference = {o["id"]: embedded.get(o["name"]).points for o in objects if o["id"] in models}
    else:
        reference = {i: m.points for i, m in read_models(trained).items()}
    out = {}
    for oid, pts in reference.items():
        if oid in models:
            alignment = frame_between(models[oid].points, pts)
            if not alignment.same_frame:
                out[oid] = alignment
    return out


def _carry(poses: dict, obj_ids: list[int], frames: dict) -> dict:
    """The network's poses (of its training models' frames) as poses of the data's models."""
    from perception.geometry.model_frames import carry_pose

    for m, (R, t) in poses.items():
        R, t = R.copy(), t.copy()
        for j, oid in enumerate(obj_ids):
            if oid in frames:
                R[j], t[j] = carry_pose(R[j], t[j], frames[oid].T)
        poses[m] = (R, t)
    return poses


def _network_poses(nets: _Networks, cfg: EvalConfig, b: dict, times: dict) -> dict:
    """method -> (R, t) arrays for the batch, from the network and its refiner."""
    poses: dict[str, tuple] = {}
    if nets.net is None:
        return poses
    n = len(b["obj"])
    t0 = time.perf_counter()
    R, t, _, emb = predict.estimate(nets.net, b)
    poses[nets.name] = (R.cpu().numpy(), t.cpu().numpy())
    times[nets.name].append((time.perf_counter() - t0) / n)
    if nets.ref is not None:
        t1 = time.perf_counter()
        Rr, tr = predict.refine(nets.ref, b, emb, R, t, cfg.iterations)
        key = f"{nets.name} + refiner x{cfg.iterations}"
        poses[key] = (Rr.cpu().numpy(), tr.cpu().numpy())
        times[key].append(times[nets.name][-1] + (time.perf_counter() - t1) / n)
    return poses


def _icp_poses(nets, cfg, methods, poses, solver, pts, j, records, times) -> None:
    """ICP from the network's (last) pose and from coarse starts, for instance j."""
    if cfg.icp and nets.net is not None:
        t0 = time.perf_counter()
        start = methods[1] if nets.ref is not None else nets.name
        r = solver.refine(pts, poses[start][0][j], poses[start][1][j])
        records[f"{nets.name} + ICP"].append((r.R, r.t))
        times[f"{nets.name} + ICP"].append(times[start][-1] + time.perf_counter() - t0)
    if cfg.with_coarse_icp:
        t0 = time.perf_counter()
        r = solver.from_coarse(pts)
        records[ICP_COARSE].append((r.R, r.t))
        times[ICP_COARSE].append(time.perf_counter() - t0)


def _missing(ds: PoseDataset, ids: list[int]) -> dict[int, int]:
    """Targets per object that the data set could not use (too few depth points): failures."""
    kept = np.bincount(np.asarray(ds.cache.arrays["obj_id"]), minlength=max(ids) + 1)
    wanted: dict[int, int] = {}
    for inst in ds.split.instances:
        if inst.obj_id in ids and inst.visib_fract >= ds.cfg.min_visib_fract:
            wanted[inst.obj_id] = wanted.get(inst.obj_id, 0) + 1
    return {k: max(0, v - int(kept[k])) for k, v in wanted.items()}


def _error_rows(
    records: list, meta: list[dict], ds: PoseDataset, turns: dict[int, list[np.ndarray]]
) -> list[dict]:
    rows = []
    for (R, t), info in zip(records, meta, strict=True):
        model = ds.models[info["obj_id"]]
        p = model.points
        shape_turns = turns.get(info["obj_id"], [])
        rows.append(
            {
                "obj_id": info["obj_id"],
                "add": metrics.add(R, t, info["R"], info["t"], p),
                "adds": metrics.adds(R, t, info["R"], info["t"], p),
                "add_s": metrics.add_or_adds(R, t, info["R"], info["t"], p, model.symmetric),
                "re": metrics.rotation_error_deg(R, info["R"]),
                "re_shape": metrics.rotation_error_up_to_turns_deg(R, info["R"], shape_turns),
                "te": metrics.translation_error(t, info["t"]),
                "visib_fract": info["visib_fract"],
                "invisib_surface": info["invisib_surface"],
            }
        )
    return rows


def _instance_meta(batch: dict, j: int) -> dict:
    return {
        "obj_id": int(batch["obj_id"][j]),
        "R": batch["R"][j].numpy().astype(np.float64),
        "t": batch["t"][j].numpy().astype(np.float64),
        "visib_fract": float(batch["visib_fract"][j]),
        "invisib_surface": float(batch["invisib_surface"][j]),
    }


@torch.no_grad()
def run_methods(cfg: EvalConfig, device: torch.device) -> dict:
    """Per-instance errors of every method, with the object and visibility of each instance."""
    nets = _networks(cfg, device)
    ids = [o["id"] for o in nets.objects]
    sample = replace(EVALUATION, crop=CropConfig(crop=nets.crop), n_points=nets.n_points)
    ds = PoseDataset(
        cfg.data,
        cfg.split,
        ids,
        sample,
        _mask_source(cfg),
        cfg.depth_noise,
        cfg.cache,
        cfg.progress,
    )
    methods = nets.methods(cfg)
    frames = model_frames(nets.objects, ds.models, cfg.trained_models) if nets.net else {}
    records: dict[str, list] = {m: [] for m in methods}
    times: dict[str, list] = {m: [] for m in methods}
    meta, icps = [], {}
    from tqdm import tqdm

    total = len(ds) if cfg.max_instances is None else min(len(ds), cfg.max_instances)
    bar = tqdm(
        total=total, unit="instance", desc=f"evaluating {cfg.split}", disable=not cfg.progress
    )
    for batch in DataLoader(ds, batch_size=16, shuffle=False):
        batch["rgb"] = colour_input(batch["rgb"], cfg.colour)
        poses = _network_poses(nets, cfg, {k: v.to(device) for k, v in batch.items()}, times)
        if frames:
            poses = _carry(poses, [int(i) for i in batch["obj_id"]], frames)
        pts = batch["points"].numpy().astype(np.float64)
        for j in range(len(batch["obj"])):
            info = _instance_meta(batch, j)
            model = ds.models[info["obj_id"]]
            if info["obj_id"] not in icps:  # one solver (and KD-tree) per object
                icps[info["obj_id"]] = PointToPlaneIcp(model.points, model.normals)
            solver = icps[info["obj_id"]]
            _icp_poses(nets, cfg, methods, poses, solver, pts[j], j, records, times)
            for m, (R, t) in poses.items():
                records[m].append((R[j], t[j]))
            meta.append(info)
        bar.update(len(batch["obj"]))
        if cfg.max_instances is not None and len(meta) >= cfg.max_instances:
            break
    bar.close()
    held = [o for o in ids if o in ds.models]  # the network's objects this data set holds
    from perception.evaluation.shape_turns import shape_turns

    turns = {
        o: shape_turns(cfg.data, o, ds.models[o].points) for o in held if not ds.models[o].symmetric
    }
    return {
        "methods": methods,
        "errors": {m: _error_rows(records[m], meta, ds, turns) for m in methods},
        "shape_turns": {str(o): len(v) for o, v in turns.items()},
        "times": times,
        "objects": [o for o in nets.objects if o["id"] in ds.models],
        "models": {o: (ds.models[o].diameter, ds.models[o].symmetric) for o in held},
        "missing": _missing(ds, held) if cfg.max_instances is None else {},
        "model_frames": {
            str(o): {"residual_mm": round(1000 * a.residual_m, 2)} for o, a in frames.items()
        },
    }


def merge_runs(runs: list[dict], kinds: tuple[str, ...]) -> dict:
    """One run whose methods are each method under each mask source, side by side."""
    merged = {
        "methods": [],
        "errors": {},
        "times": {},
        "objects": runs[0]["objects"],
        "models": runs[0]["models"],
        "missing": {},
        "missing_by_method": {},
    }
    for run, kind in zip(runs, kinds, strict=True):
        for m in run["methods"]:
            name = f"{m} [{kind} masks]"
            merged["methods"].append(name)
            merged["errors"][name] = run["errors"][m]
            merged["times"][name] = run["times"][m]
            merged["missing_by_method"][name] = run.get("missing_by_method", {}).get(
                m, run["missing"]
            )
    return merged


def summarize(run: dict) -> dict:
    out = {
        "methods": {},
        "objects": run["objects"],
        "model_frames": run.get("model_frames", {}),
        "shape_turns": run.get("shape_turns", {}),
    }
    for m in run["methods"]:
        rows = run["errors"][m]
        per_obj = {}
        all_adds, all_addS, rot_nonsym, rot_shape = [], [], [], []
        for o in run["objects"]:
            diam, sym = run["models"][o["id"]]
            mine = [r for r in rows if r["obj_id"] == o["id"]]
            miss = run.get("missing_by_method", {}).get(m, run["missing"]).get(o["id"], 0)
            adds = np.array([r["adds"] for r in mine] + [np.inf] * miss)
            add_s = np.array([r["add_s"] for r in mine] + [np.inf] * miss)
            all_adds.extend(adds.tolist())
            all_addS.extend(add_s.tolist())
            if not sym:  # a missed instance counts as the worst rotation
                rot_nonsym.extend([r["re"] for r in mine] + [180.0] * miss)
                # rows written before the shape's turns were measured lack them
                rot_shape.extend([r.get("re_shape", np.nan) for r in mine] + [180.0] * miss)
            if len(adds) == 0:
                continue
            per_obj[o["name"]] = {
                "n": len(adds),
                "failed": miss,
                "adds_auc": 100 * metrics.auc(adds),
                "add_s_auc": 100 * metrics.auc(add_s),
                "adds_under_2cm": 100 * metrics.share_below(adds, 0.02),
                "add_s_under_10pct_diameter": 100 * metrics.share_below(add_s, 0.1 * diam),
                "rotation_error_deg": float(np.mean([r["re"] for r in mine])) if mine else None,
                "rotation_error_median_deg": float(np.median([r["re"] for r in mine]))
                if mine
                else None,
                "translation_error_cm": 100 * float(np.mean([r["te"] for r in mine]))
                if mine
                else None,
            }
        keys = ("adds_auc", "add_s_auc", "adds_under_2cm", "add_s_under_10pct_diameter")
        out["methods"][m] = {
            "per_object": per_obj,
            "mean_over_objects": {k: float(np.mean([v[k] for v in per_obj.values()])) for k in keys}
            if per_obj
            else {},
            "all_instances": {
                "adds_auc": 100 * metrics.auc(np.array(all_adds)),
                "add_s_auc": 100 * metrics.auc(np.array(all_addS)),
                "n": len(all_adds),
                "rotation_error_median_non_symmetric_deg": float(np.median(rot_nonsym))
                if rot_nonsym
                else None,
                "rotation_error_up_to_shape_turns_median_non_symmetric_deg": float(
                    np.median(rot_shape)
                )
                if rot_shape and not np.isnan(rot_shape).any()
                else None,
            },
            "ms_per_object": 1000 * float(np.mean(run["times"][m])) if run["times"][m] else None,
        }
        if rows and "confident" in rows[0]:
            from perception.evaluation.verified_evaluation import confidence_summary

            out["methods"][m]["confidence"] = confidence_summary(rows)
    return out


def hidden_percent(row: dict) -> float:
    """An instance's invisible surface percentage: the recorded one (scenes.visibility), or,
    for data sets written before it, the share of its unoccluded mask hidden."""
    hidden = row.get("invisib_surface", -1.0)
    return 100 * (hidden if hidden is not None and hidden >= 0 else 1 - row["visib_fract"])


def occlusion_curve(rows: list[dict], step: int = 10) -> list:
    """ADD(S) < 2 cm accuracy and ADD(S) AUC per bin of invisible surface percentage
    (`hidden_percent`), as the paper's occlusion figure."""
    bins = np.arange(0, 101, step)
    hidden = np.array([hidden_percent(r) for r in rows])
    # a failure's error is infinite (None once written to JSON)
    errors = np.array([np.inf if r["add_s"] is None else r["add_s"] for r in rows], float)
    out = []
    for lo, hi in zip(bins[:-1], bins[1:], strict=True):
        sel = (hidden >= lo) & ((hidden < hi) | (hi == 100))
        out.append(
            {
                "bin": f"{lo}-{hi}",
                "n": int(sel.sum()),
                "accuracy": 100 * float((errors[sel] < 0.02).mean()) if sel.any() else None,
                "auc": 100 * metrics.auc(errors[sel]) if sel.any() else None,
            }
        )
    return out


def occlusion_lines(summary: dict) -> list[str]:
    """The occlusion curves as a table (markdown): ADD(S) < 2 cm and AUC per bin."""
    curves = summary.get("occlusion")
    if not curves:
        return []
    methods = list(curves)
    bins = [c["bin"] for c in curves[methods[0]]]
    lines = [
        "",
        "By invisible surface percentage (the share of the surface an object shows alone that "
        "others hide): ADD(S) < 2 cm (%) / ADD(S) AUC per bin, instances in brackets.",
        "",
        "| invisible surface (%) | " + " | ".join(methods) + " |",
        "|---|" + "---:|" * len(methods),
    ]
    for k, b in enumerate(bins):
        cells = []
        for m in methods:
            c = curves[m][k]
            cells.append("-" if c["accuracy"] is None else f"{c['accuracy']:.1f} / {c['auc']:.1f}")
        n = curves[methods[0]][k]["n"]
        lines.append(f"| {b} ({n}) | " + " | ".join(cells) + " |")
    return lines


def markdown(summary: dict, title: str) -> str:
    methods = list(summary["methods"])
    head = "| object | " + " | ".join(f"{m} ADD-S | {m} ADD(S)" for m in methods) + " |"
    frames = summary.get("model_frames") or {}
    names = {str(o["id"]): o["name"] for o in summary["objects"]}
    carried = (
        [
            "The network's poses are of its training models' frames; these objects' models lie "
            "in others, and each pose was carried over (perception.geometry.model_frames; the "
            "models' mean distance once aligned): "
            + ", ".join(f"{names.get(k, k)} {v['residual_mm']:.1f} mm" for k, v in frames.items())
            + ".",
            "",
        ]
        if frames
        else []
    )
    lines = [
        f"# {title}",
        "",
        "AUC of the accuracy-threshold curve, thresholds 0 to 10 cm, %.",
        "",
        *carried,
        head,
        "|---|" + "---:|---:|" * len(methods),
    ]
    for o in summary["objects"]:
        cells = []
        for m in methods:
            v = summary["methods"][m]["per_object"].get(o["name"])
            cells += [f"{v['adds_auc']:.1f}", f"{v['add_s_auc']:.1f}"] if v else ["", ""]
        lines.append(
            f"| {o['name']}{' (sym)' if o['symmetric'] else ''} | " + " | ".join(cells) + " |"
        )
    cells = []
    for m in methods:
        v = summary["methods"][m]["mean_over_objects"]
        cells += [f"**{v['adds_auc']:.1f}**", f"**{v['add_s_auc']:.1f}**"] if v else ["", ""]
    lines.append("| mean over objects | " + " | ".join(cells) + " |")
    cells = []
    for m in methods:
        v = summary["methods"][m]["all_instances"]
        cells += [f"{v['adds_auc']:.1f}", f"{v['add_s_auc']:.1f}"]
    lines.append("| all instances | " + " | ".join(cells) + " |")
    lines += [
        "",
        "| method | ADD-S < 2 cm | ADD(S) < 10% diameter | rotation error, median over the "
        "non-symmetric instances (deg) | the same, up to the shape's turns (deg) | "
        "ms per object |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for m in methods:
        v = summary["methods"][m]
        mo = v["mean_over_objects"]
        ms = f"{v['ms_per_object']:.1f}" if v["ms_per_object"] is not None else ""
        rot = v["all_instances"].get("rotation_error_median_non_symmetric_deg")
        rot = f"{rot:.1f}" if rot is not None else ""
        shape = v["all_instances"].get("rotation_error_up_to_shape_turns_median_non_symmetric_deg")
        shape = f"{shape:.1f}" if shape is not None else ""
        if mo:
            lines.append(
                f"| {m} | {mo['adds_under_2cm']:.1f} | "
                f"{mo['add_s_under_10pct_diameter']:.1f} | {rot} | {shape} | {ms} |"
            )
    lines += turns_lines(summary)
    lines += confidence_lines(summary)
    lines += occlusion_lines(summary)
    return "\n".join(lines) + "\n"


def turns_lines(summary: dict) -> list[str]:
    """What "up to the shape's turns" forgave, object by object (markdown)."""
    turns = summary.get("shape_turns", {})
    if not turns:
        return []
    from perception.evaluation.shape_turns import settings_text

    names = {str(o["id"]): o["name"] for o in summary["objects"]}
    listed = ", ".join(f"{names.get(o, o)} {n}" for o, n in turns.items())
    return [
        "",
        "Up to the shape's turns: the smallest rotation error over the truth and the truth turned "
        f"by each of its shape's near-symmetries (perception.verification.symmetries: "
        f"{settings_text()}), what only the texture tells apart. Turns per non-symmetric "
        f"object: {listed}.",
    ]


def confidence_lines(summary: dict) -> list[str]:
    """How often the verified methods' confidence flag is right (markdown)."""
    rows = [(m, v["confidence"]) for m, v in summary["methods"].items() if "confidence" in v]
    if not rows:
        return []

    def pct(x: float | None) -> str:
        return "" if x is None else f"{x:.1f}"

    lines = [
        "",
        "| method | flagged confident (%) | confident within 2 cm ADD(S) (%) | "
        "ambiguous within 2 cm (%) |",
        "|---|---:|---:|---:|",
    ]
    for m, c in rows:
        lines.append(
            f"| {m} | {pct(c['confident_share'])} | {pct(c['confident_within_2cm'])} | "
            f"{pct(c['ambiguous_within_2cm'])} |"
        )
    return lines


def plots(run: dict, summary: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    th = np.linspace(0, 0.1, 201)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for m in run["methods"]:
        rows = run["errors"][m]
        adds = np.array([r["adds"] for r in rows])
        add_s = np.array([r["add_s"] for r in rows])
        for ax, e in zip(axes, (adds, add_s), strict=True):
            ax.plot(th * 100, [(e < x).mean() * 100 for x in th], label=m)
    for ax, t in zip(axes, ("ADD-S", "ADD(S)"), strict=True):
        ax.set(xlabel="threshold (cm)", ylabel="accuracy (%)", title=t, ylim=(0, 100))
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "auc_curves.png", dpi=100)
    plt.close(fig)

    per_object_plot(summary, out / "per_object.png")
    occlusion_plot(run, out / "occlusion.png")


def per_object_plot(summary: dict, path: Path, title: str = "") -> None:
    """ADD(S) AUC per object, a bar per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [o["name"] for o in summary["objects"]]
    methods = list(summary["methods"])
    fig, ax = plt.subplots(figsize=(12, 4.5))
    w = 0.8 / max(1, len(methods))
    for k, m in enumerate(methods):
        vals = [summary["methods"][m]["per_object"].get(n, {}).get("add_s_auc", 0) for n in names]
        ax.bar(np.arange(len(names)) + k * w, vals, w, label=m)
    ax.set_xticks(np.arange(len(names)) + 0.4 - w / 2, names, rotation=60, ha="right", fontsize=8)
    ax.set(ylabel="ADD(S) AUC (%)", ylim=(0, 100), title=title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def occlusion_plot(run: dict, path: Path, title: str = "") -> None:
    """ADD(S) < 2 cm and ADD(S) AUC against the invisible surface percentage, a line per
    method, as the paper's occlusion figure."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for m in run["methods"]:
        curve = [c for c in occlusion_curve(run["errors"][m]) if c["accuracy"] is not None]
        xs = [int(c["bin"].split("-")[0]) + 5 for c in curve]
        axes[0].plot(xs, [c["accuracy"] for c in curve], "o-", label=m)
        axes[1].plot(xs, [c["auc"] for c in curve], "o-", label=m)
    for ax, what in zip(axes, ("ADD(S) < 2 cm (%)", "ADD(S) AUC (%)"), strict=True):
        ax.set(xlabel="invisible surface (%)", ylabel=what, ylim=(0, 100), xlim=(0, 100))
        ax.legend(fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _with_verified(cfg: EvalConfig, run: dict, device: torch.device) -> dict:
    """`run` with the verified methods' rows beside its own (`verified_evaluation`)."""
    if not cfg.verify:
        return run
    from perception.evaluation.verified_evaluation import run_verified

    ver = run_verified(cfg, device)
    missing = {m: run["missing"] for m in run["methods"]} | ver["missing_by_method"]
    return {
        **run,
        "methods": run["methods"] + ver["methods"],
        "errors": {**run["errors"], **ver["errors"]},
        "times": {**run["times"], **ver["times"]},
        "missing_by_method": missing,
    }


def evaluate(cfgs: list[EvalConfig], device: torch.device) -> tuple[dict, dict]:
    """Run each configuration (one per mask source) and summarise them side by side: the
    merged per-instance run and its summary with occlusion curves."""
    runs = [_with_verified(c, run_methods(c, device), device) for c in cfgs]
    run = runs[0] if len(runs) == 1 else merge_runs(runs, tuple(c.masks for c in cfgs))
    summary = summarize(run)
    summary["occlusion"] = {m: occlusion_curve(run["errors"][m]) for m in run["methods"]}
    return run, summary


def write_outputs(run: dict, summary: dict, out: Path, title: str) -> str:
    """results.md, results.json and the plots in `out`; returns the markdown."""
    out.mkdir(parents=True, exist_ok=True)
    md = markdown(summary, title)
    (out / "results.md").write_text(md)
    (out / "results.json").write_text(json.dumps(summary, indent=1))
    with (out / "instances.jsonl").open("w") as f:  # every instance's errors, to analyse
        for method, rows in run["errors"].items():
            for row in rows:
                f.write(json.dumps({"method": method, **_plain(row)}) + "\n")
    plots(run, summary, out)
    return md


def _plain(row: dict) -> dict:
    """A per-instance row with JSON's types: numpy scalars as floats, infinite values as null
    (an error: no pose, a failure; a verified pose's margin: no rival hypothesis, its score
    not null)."""
    out = {}
    for k, v in row.items():
        if isinstance(v, np.generic):
            v = v.item()
        if isinstance(v, float) and not np.isfinite(v):
            v = None
        out[k] = v
    return out
