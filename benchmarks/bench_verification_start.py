"""How far W-PoseNet's pose alone takes verification: per instance of a split, the search from
the network's refined pose and its near-symmetric twins only (no ICP coarse starts) against
today's full search, each one's error and time, and for a range of score thresholds how many
instances a "trust the network above this score" rule would spare the full search and how
many of those it would get wrong. What verification that starts from the network can save
grows with how often the network lands in the right basin.

python benchmarks/bench_verification_start.py --data data/proxy --split val [--images 40]
    [--out benchmarks/results/verification_start.json]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from report import cpu_name, write_json  # noqa: E402

from perception.data.bop import BopSplit, read_models  # noqa: E402
from perception.estimator import PoseEstimator  # noqa: E402
from perception.geometry import metrics  # noqa: E402
from perception.verification.models import from_bop  # noqa: E402
from perception.verification.score import Observation  # noqa: E402
from perception.verification.verifier import PoseVerifier, VerifierConfig  # noqa: E402

THRESHOLD = 0.02  # metres ADD(S): a pose counts as right within this


def instances(
    data: Path, split: str, images: int, checkpoint: Path | None = None, refiner: Path | None = None
) -> list[dict]:
    sp, models = BopSplit(data, split), read_models(data)
    textured = {m.name: m for m in from_bop(data).values()}
    est = PoseEstimator.from_checkpoint(checkpoint, refiner)
    searches = {
        "network": PoseVerifier(textured, VerifierConfig(coarse=False)),
        "full": PoseVerifier(textured, VerifierConfig()),
    }
    rows = []
    for sid, iid in sp.images[:images]:
        rgb, depth, K = sp.rgb(sid, iid), sp.depth(sid, iid), sp.K(sid, iid)
        insts = [i for i in sp.instances_of(sid, iid) if i.obj_id in models]
        masks = {models[i.obj_id].name: sp.mask_visib(i) for i in insts}
        poses = est.estimate(rgb, depth, K, masks, 2, verify=False)
        for inst in insts:
            m = models[inst.obj_id]
            obs = Observation.from_frame(rgb, depth, masks[m.name], K)
            if m.name not in poses or len(obs.points) < 6:
                continue
            start = [tuple(poses[m.name][:2])]
            row = {"object": m.name}
            for name, verifier in searches.items():
                prepared = verifier.model(m.name)  # its preparation is not the search's time
                t = time.perf_counter()
                v = prepared.verify(obs, start)
                seconds = time.perf_counter() - t
                err = metrics.add_or_adds(v.R, v.t, inst.R, inst.t, m.points, m.symmetric)
                row[name] = {"error": err, "ms": 1000 * seconds, "score": v.score}
            rows.append(row)
    return rows


def gates(rows: list[dict], thresholds: list[float]) -> list[dict]:
    """For each threshold: the share of instances whose network-only search scores at least it
    (spared the full search), and how many of those are wrong where the full search is right."""
    out = []
    for T in thresholds:
        kept = [r for r in rows if r["network"]["score"] >= T]
        worse = [
            r for r in kept if r["network"]["error"] >= THRESHOLD and r["full"]["error"] < THRESHOLD
        ]
        out.append({"threshold": T, "spared": len(kept) / len(rows), "made_wrong": len(worse)})
    return out


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--split", default="val")
    p.add_argument("--images", type=int, default=40)
    p.add_argument("--thresholds", type=float, nargs="+", default=[1.6, 1.8, 2.0, 2.2])
    p.add_argument("--checkpoint", type=Path, help="a W-PoseNet checkpoint (default: shipped)")
    p.add_argument("--refiner", type=Path, help="its refiner (default: the shipped one's)")
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/verification_start.json"))
    args = p.parse_args(argv)
    import torch

    torch.set_num_threads(1)
    rows = instances(args.data, args.split, args.images, args.checkpoint, args.refiner)
    summary = {
        name: {
            "within_2cm": float(np.mean([r[name]["error"] < THRESHOLD for r in rows])),
            "median_ms": float(np.median([r[name]["ms"] for r in rows])),
        }
        for name in ("network", "full")
    }
    result = {
        "benchmark": "verification_start",
        "data": str(args.data),
        "split": args.split,
        "checkpoint": str(args.checkpoint or "shipped"),
        "instances": len(rows),
        "machine": {"cpu": cpu_name(), "cores": os.cpu_count()},
        "searches": summary,
        "gates": gates(rows, args.thresholds),
        "rows": rows,
    }
    print(f"{args.data}/{args.split}: {len(rows)} instances, one thread")
    for name, s in summary.items():
        print(
            f"{name + ' search':16s} within 2 cm {100 * s['within_2cm']:5.1f}%, "
            f"median {s['median_ms']:.1f} ms an object"
        )
    for g in result["gates"]:
        print(
            f"trust the network at score >= {g['threshold']:.1f}: spares {100 * g['spared']:.0f}%"
            f" of the full searches, {g['made_wrong']} of those wrong where it was right"
        )
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
