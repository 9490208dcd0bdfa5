"""The DCM head's per-pixel model coordinates against the truth, per object, beside the error of
the best constant (each object's mean model coordinate over the same points): how much of each
object's surface the head has learned to place (`python -m perception.evaluate --dcm`).

error = mean_i || p_i - p_hat_i ||, with p_i the observed point's true model coordinate;
constant = mean_i || p_i - c_o ||, c_o the mean of object o's p_i; ratio = error / constant
(1 for a head that learned nothing, 0 for a perfect one).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader

from perception.data.crops import CropConfig
from perception.data.pose_dataset import EVALUATION, PoseDataset, SampleConfig
from perception.errors import PerceptionError
from perception.nn import registry


@torch.no_grad()
def dcm_errors(
    checkpoint: Path,
    data: Path,
    split: str = "test",
    max_instances: int | None = None,
    cache: Path | None = None,
    device: torch.device | None = None,
) -> dict:
    """Per object: instances, the head's mean per-pixel error and the constant's (metres)."""
    device = device or torch.device("cpu")
    net, ckpt = registry.load(checkpoint, "wposenet", device)
    if getattr(net, "dcm", None) is None:
        raise PerceptionError(f"{checkpoint} has no DCM head (trained with --no-dcm)")
    objects = ckpt["objects"]
    sample = SampleConfig(
        crop=CropConfig(crop=ckpt["train"]["crop"]),
        n_points=ckpt["train"]["points"],
        n_model_points=EVALUATION.n_model_points,
        augmentation=EVALUATION.augmentation,
        seed=EVALUATION.seed,
    )
    ds = PoseDataset(data, split, [o["id"] for o in objects], sample, cache_root=cache)
    err: dict[int, list[float]] = {}
    gt: dict[int, list[np.ndarray]] = {}
    seen = 0
    for b in DataLoader(ds, batch_size=16, shuffle=False):
        b = {k: v.to(device) for k, v in b.items()}
        _, _, canon, _ = net(b["rgb"], b["points"], b["choose"], b["obj"])
        e = (canon.float() - b["canonical"]).norm(dim=-1).mean(dim=1).cpu().numpy()
        for j, o in enumerate(b["obj_id"].cpu().numpy().tolist()):
            err.setdefault(o, []).append(float(e[j]))
            gt.setdefault(o, []).append(b["canonical"][j].cpu().numpy())
        seen += len(e)
        if max_instances is not None and seen >= max_instances:
            break
    rows = {}
    for o in objects:
        if o["id"] not in err:
            continue
        points = gt[o["id"]]
        centre = np.concatenate(points).mean(axis=0)
        const = np.mean([np.linalg.norm(p - centre, axis=1).mean() for p in points])
        mine = float(np.mean(err[o["id"]]))
        rows[o["name"]] = {
            "n": len(err[o["id"]]),
            "symmetric": bool(o["symmetric"]),
            "dcm_error": mine,
            "constant_error": float(const),
            "ratio": mine / float(const),
        }
    return {"checkpoint": str(checkpoint), "split": split, "objects": rows}


def dcm_markdown(result: dict) -> str:
    lines = [
        f"# The DCM head of {result['checkpoint']} on {result['split']}",
        "",
        "Mean per-pixel error of the predicted model coordinates, and of the best constant.",
        "",
        "| object | instances | DCM error (cm) | constant (cm) | ratio |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, r in result["objects"].items():
        lines.append(
            f"| {name}{' (sym)' if r['symmetric'] else ''} | {r['n']} | "
            f"{100 * r['dcm_error']:.1f} | {100 * r['constant_error']:.1f} | {r['ratio']:.2f} |"
        )
    non_sym = [r["ratio"] for r in result["objects"].values() if not r["symmetric"]]
    if non_sym:
        lines += [
            "",
            f"Non-symmetric objects: ratio {np.mean(non_sym):.2f} on average, "
            f"{max(non_sym):.2f} at worst.",
        ]
    return "\n".join(lines) + "\n"
