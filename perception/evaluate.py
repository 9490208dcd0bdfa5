"""Evaluate pose estimators on a BOP split the way the paper measures: YCB-Video AUCs and more.

    python -m perception.evaluate --data DIR [--checkpoint C] [--refiner R] [--iterations 2]
        [--split test] [--icp] [--out DIR]

Without --checkpoint or --icp it evaluates the shipped W-PoseNet and refiner.

Per object and overall: ADD-S AUC and ADD(S) AUC (thresholds 0 to 10 cm), the share
under 2 cm, ADD(S) under 10% of the diameter (LineMOD), rotation and translation errors,
accuracy against the invisible-surface percentage, and inference time per object.
Targets are the instances at least 10% visible; one too sparse to estimate counts as a
failure (infinite error). Writes results.md, results.json and PNG plots.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader

from perception import checkpoint, metrics, models, predict
from perception.dataset import Augmentation, CropConfig, PoseDataset
from perception.estimator import shipped_weights
from perception.icp import PointToPlaneIcp
from scenes.outputs import refuse_overwrite

OUTPUTS = ("results.md", "results.json", "auc_curves.png", "per_object.png", "occlusion.png")


def _load(path: Path, kinds, device):
    ckpt = checkpoint.load(path, kinds, map_location=device)
    net = models.build(ckpt["architecture"], ckpt["config"]).to(device)
    net.load_state_dict(ckpt["model"])
    return net.eval(), ckpt


def run_methods(
    data: Path,
    split: str,
    checkpoint_path: Path | None,
    refiner_path: Path | None,
    iterations: int,
    icp: bool,
    max_instances: int | None,
    device: torch.device,
    cache: Path | None = None,
    progress: bool = True,
    masks: str = "oracle",
    segmentation: Path | None = None,
    depth_noise: bool = False,
    coarse_icp: bool | None = None,
) -> dict:
    """Per-instance errors of every method, with the object and visibility of each instance.

    `icp` adds ICP started from the network's pose and, unless `coarse_icp` is False, the
    network-free ICP baseline from coarse starts.
    """
    coarse_icp = icp if coarse_icp is None else coarse_icp
    net = ref = None
    if checkpoint_path is not None:
        net, ckpt = _load(checkpoint_path, models.ESTIMATORS, device)
        objects = ckpt["objects"]
        crop, n_points = ckpt["train"]["crop"], ckpt["train"]["points"]
        if refiner_path is not None:
            ref, rc = _load(refiner_path, "refiner", device)
            if [o["id"] for o in rc["objects"]] != [o["id"] for o in objects]:
                raise checkpoint.CheckpointError("the refiner serves another object set")
    else:
        from perception.bop import read_models

        ms = read_models(data, n_points=8)
        objects = [
            {"id": i, "name": m.name, "symmetric": m.symmetric} for i, m in sorted(ms.items())
        ]
        crop, n_points = 96, 500
    ids = [o["id"] for o in objects]
    ds = PoseDataset(
        data,
        split,
        ids,
        CropConfig(crop=crop),
        n_points,
        500,
        Augmentation.none(),
        cache_root=cache,
        progress=progress,
        masks=masks,
        segmentation=segmentation,
        depth_noise=depth_noise,
    )
    loader = DataLoader(ds, batch_size=16, shuffle=False)
    name = ckpt["architecture"] if net is not None else None
    methods = []
    if net is not None:
        methods.append(name)
        if ref is not None:
            methods.append(f"{name} + refiner x{iterations}")
        if icp:
            methods.append(f"{name} + ICP")
    if coarse_icp:
        methods.append("ICP (coarse start)")
    records: dict[str, list] = {m: [] for m in methods}
    times: dict[str, list] = {m: [] for m in methods}
    meta = []
    from tqdm import tqdm

    total = len(ds) if max_instances is None else min(len(ds), max_instances)
    bar = tqdm(total=total, unit="instance", desc=f"evaluating {split}", disable=not progress)
    icps: dict[int, PointToPlaneIcp] = {}
    with torch.no_grad():
        for batch in loader:
            b = {k: v.to(device) for k, v in batch.items()}
            n = len(b["obj"])
            poses: dict[str, tuple] = {}
            if net is not None:
                t0 = time.perf_counter()
                R, t, _, emb = predict.estimate(net, b)
                poses[name] = (R.cpu().numpy(), t.cpu().numpy())
                times[name].append((time.perf_counter() - t0) / n)
                if ref is not None:
                    t1 = time.perf_counter()
                    Rr, tr = predict.refine(ref, b, emb, R, t, iterations)
                    key = f"{name} + refiner x{iterations}"
                    poses[key] = (Rr.cpu().numpy(), tr.cpu().numpy())
                    times[key].append(times[name][-1] + (time.perf_counter() - t1) / n)
            pts = batch["points"].numpy().astype(np.float64)
            for j in range(n):
                obj_id = int(batch["obj_id"][j])
                model = ds.models[obj_id]
                if icp or coarse_icp:
                    solver = icps.setdefault(obj_id, PointToPlaneIcp(model.points, model.normals))
                if icp and net is not None:
                    t0 = time.perf_counter()
                    start = methods[1] if ref is not None else name
                    r = solver.refine(pts[j], poses[start][0][j], poses[start][1][j])
                    records[f"{name} + ICP"].append((r.R, r.t))
                    network_s = times[start][-1]
                    times[f"{name} + ICP"].append(network_s + time.perf_counter() - t0)
                if coarse_icp:
                    t0 = time.perf_counter()
                    r = solver.from_coarse(pts[j])
                    records["ICP (coarse start)"].append((r.R, r.t))
                    times["ICP (coarse start)"].append(time.perf_counter() - t0)
                for m in methods:
                    if m in poses:
                        records[m].append((poses[m][0][j], poses[m][1][j]))
                meta.append(
                    {
                        "obj_id": obj_id,
                        "R": batch["R"][j].numpy().astype(np.float64),
                        "t": batch["t"][j].numpy().astype(np.float64),
                        "visib_fract": float(batch["visib_fract"][j]),
                    }
                )
            bar.update(n)
            if max_instances is not None and len(meta) >= max_instances:
                break
    bar.close()
    # Targets the dataset could not use (too few depth points) count as failures.
    used = ds.cache.arrays
    missing = {}
    if max_instances is None:
        kept = np.bincount(np.asarray(used["obj_id"]), minlength=max(ids) + 1)
        for inst in ds.split.instances:
            if inst.obj_id in ids and inst.visib_fract >= ds.cfg.min_visib_fract:
                missing[inst.obj_id] = missing.get(inst.obj_id, 0) + 1
        missing = {k: max(0, v - int(kept[k])) for k, v in missing.items()}
    errors = {}
    for m in methods:
        rows = []
        for (R, t), info in zip(records[m], meta, strict=True):
            model = ds.models[info["obj_id"]]
            p = model.points
            rows.append(
                {
                    "obj_id": info["obj_id"],
                    "add": metrics.add(R, t, info["R"], info["t"], p),
                    "adds": metrics.adds(R, t, info["R"], info["t"], p),
                    "re": metrics.rotation_error_deg(R, info["R"]),
                    "te": metrics.translation_error(t, info["t"]),
                    "visib_fract": info["visib_fract"],
                }
            )
        errors[m] = rows
    return {
        "methods": methods,
        "errors": errors,
        "times": times,
        "objects": objects,
        "models": {o: (ds.models[o].diameter, ds.models[o].symmetric) for o in ids},
        "missing": missing,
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
            merged["missing_by_method"][name] = run["missing"]
    return merged


def summarize(run: dict) -> dict:
    out = {"methods": {}, "objects": run["objects"]}
    for m in run["methods"]:
        rows = run["errors"][m]
        per_obj = {}
        all_adds, all_addS = [], []
        for o in run["objects"]:
            diam, sym = run["models"][o["id"]]
            mine = [r for r in rows if r["obj_id"] == o["id"]]
            miss = run.get("missing_by_method", {}).get(m, run["missing"]).get(o["id"], 0)
            adds = np.array([r["adds"] for r in mine] + [np.inf] * miss)
            add_s = np.array([r["adds"] if sym else r["add"] for r in mine] + [np.inf] * miss)
            all_adds.extend(adds.tolist())
            all_addS.extend(add_s.tolist())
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
            },
            "ms_per_object": 1000 * float(np.mean(run["times"][m])) if run["times"][m] else None,
        }
    return out


def occlusion_curve(rows: list[dict], models_: dict, step: int = 10) -> list:
    """ADD(S) < 2 cm accuracy per bin of invisible surface percentage (1 - visib_fract)."""
    bins = np.arange(0, 101, step)
    hidden = np.array([100 * (1 - r["visib_fract"]) for r in rows])
    ok = np.array([(r["adds"] if models_[r["obj_id"]][1] else r["add"]) < 0.02 for r in rows])
    out = []
    for lo, hi in zip(bins[:-1], bins[1:], strict=True):
        sel = (hidden >= lo) & (hidden < hi)
        out.append(
            {
                "bin": f"{lo}-{hi}",
                "n": int(sel.sum()),
                "accuracy": 100 * float(ok[sel].mean()) if sel.any() else None,
            }
        )
    return out


def markdown(summary: dict, title: str) -> str:
    methods = list(summary["methods"])
    head = "| object | " + " | ".join(f"{m} ADD-S | {m} ADD(S)" for m in methods) + " |"
    lines = [
        f"# {title}",
        "",
        "AUC of the accuracy-threshold curve, thresholds 0 to 10 cm, %.",
        "",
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
        "| method | ADD-S < 2 cm | ADD(S) < 10% diameter | ms per object |",
        "|---|---:|---:|---:|",
    ]
    for m in methods:
        v = summary["methods"][m]
        mo = v["mean_over_objects"]
        ms = f"{v['ms_per_object']:.1f}" if v["ms_per_object"] is not None else ""
        if mo:
            lines.append(
                f"| {m} | {mo['adds_under_2cm']:.1f} | "
                f"{mo['add_s_under_10pct_diameter']:.1f} | {ms} |"
            )
    return "\n".join(lines) + "\n"


def plots(run: dict, summary: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    th = np.linspace(0, 0.1, 201)
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for m in run["methods"]:
        rows = run["errors"][m]
        adds = np.array([r["adds"] for r in rows])
        add_s = np.array([r["adds"] if run["models"][r["obj_id"]][1] else r["add"] for r in rows])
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
    """ADD(S) < 2 cm against the invisible surface percentage, a line per method."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for m in run["methods"]:
        curve = occlusion_curve(run["errors"][m], run["models"])
        xs = [int(c["bin"].split("-")[0]) + 5 for c in curve if c["accuracy"] is not None]
        ys = [c["accuracy"] for c in curve if c["accuracy"] is not None]
        ax.plot(xs, ys, "o-", label=m)
    ax.set(xlabel="invisible surface (%)", ylabel="ADD(S) < 2 cm (%)", ylim=(0, 100), title=title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m perception.evaluate", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="test")
    p.add_argument(
        "--checkpoint",
        type=Path,
        help="W-PoseNet or DenseFusion checkpoint (default without --icp: the shipped weights)",
    )
    p.add_argument(
        "--refiner",
        type=Path,
        help="refiner checkpoint (the shipped one with the shipped estimator)",
    )
    p.add_argument("--iterations", type=int, default=2)
    p.add_argument("--icp", action="store_true", help="add the ICP baselines")
    p.add_argument("--max-instances", type=int)
    p.add_argument("--out", type=Path, default=Path("eval"))
    p.add_argument("--force", action="store_true", help="overwrite an earlier evaluation")
    p.add_argument("--cache", type=Path)
    p.add_argument(
        "--masks",
        choices=("oracle", "learned", "both"),
        default="oracle",
        help="the dataset's masks, the segmentation network's, or both side by side",
    )
    p.add_argument("--segmentation", type=Path, help="segmentation checkpoint (default: shipped)")
    p.add_argument(
        "--depth-noise",
        action="store_true",
        help="pass the split's clean depth through the sensor noise model (scenes.depth_noise)",
    )
    args = p.parse_args(argv)
    if args.checkpoint is None and not args.icp:
        # Neither given: the shipped W-PoseNet and its refiner.
        try:
            args.checkpoint, shipped_refiner = shipped_weights()
        except checkpoint.CheckpointError as exc:
            p.error(f"{exc}; or give --checkpoint, --icp, or both")
        args.refiner = args.refiner or shipped_refiner
    if refuse_overwrite(args.out, OUTPUTS, args.force):
        return 2
    torch.set_flush_denormal(True)
    device = torch.device("cuda" if torch.cuda.is_available() else "cpu")
    kinds = ("oracle", "learned") if args.masks == "both" else (args.masks,)
    runs = []
    try:
        for kind in kinds:
            runs.append(
                run_methods(
                    args.data,
                    args.split,
                    args.checkpoint,
                    args.refiner,
                    args.iterations,
                    args.icp,
                    args.max_instances,
                    device,
                    args.cache,
                    masks=kind,
                    segmentation=args.segmentation,
                    depth_noise=args.depth_noise,
                )
            )
    except (checkpoint.CheckpointError, FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    run = runs[0] if len(runs) == 1 else merge_runs(runs, kinds)
    summary = summarize(run)
    summary["occlusion"] = {
        m: occlusion_curve(run["errors"][m], run["models"]) for m in run["methods"]
    }
    summary["command"] = " ".join(sys.argv)
    args.out.mkdir(parents=True, exist_ok=True)
    md = markdown(summary, f"Pose accuracy on {args.data}/{args.split}")
    (args.out / "results.md").write_text(md)
    (args.out / "results.json").write_text(json.dumps(summary, indent=1))
    plots(run, summary, args.out)
    print(md)
    print(f"wrote {', '.join(OUTPUTS)} to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
