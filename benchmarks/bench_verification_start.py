"""How far W-PoseNet's pose alone takes verification: per instance of a split, the search from
the network's refined pose and its near-symmetric twins only (no ICP coarse starts), the full
search that adds them (the default), and `VerifierConfig.network_first`, which runs the first
and the second only where the first is not confident enough: each one's error and time, how
many full searches `network_first` spared; for a range of margins what it would spare with
`network_margin` there and how right those poses are; and for a range of score thresholds how
many instances a "trust the network above this score" rule would spare the full search and
how many of those it would get wrong. What verification that starts from the network can save
grows with how often the network lands in the right basin.

python benchmarks/bench_verification_start.py --data data/proxy --split val [--images 40]
    [--out benchmarks/results/verification_start.json]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from report import cpu_name, write_json  # noqa: E402

from grasp_demo.evaluation.grasp_success import wilson_interval  # noqa: E402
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
        # The network's search, and the full one where that is not confident enough.
        "network first": PoseVerifier(textured, VerifierConfig(network_first=True)),
    }
    rows = []
    for sid, iid in sp.images[:images]:
        rgb, depth, K = sp.rgb(sid, iid), sp.depth(sid, iid), sp.K(sid, iid)
        insts = [i for i in sp.instances_of(sid, iid) if i.obj_id in models]
        masks = {models[i.obj_id].name: sp.mask_visib(i) for i in insts}
        t = time.perf_counter()
        poses = est.estimate(rgb, depth, K, masks, 2, verify=False)
        network_ms = 1000 * (time.perf_counter() - t) / max(1, len(poses))
        for inst in insts:
            m = models[inst.obj_id]
            obs = Observation.from_frame(rgb, depth, masks[m.name], K)
            if m.name not in poses or len(obs.points) < 6:
                continue
            start = [tuple(poses[m.name][:2])]
            row = {"object": m.name, "symmetric": bool(m.symmetric), "network_ms": network_ms}
            for name, verifier in searches.items():
                prepared = verifier.model(m.name)  # its preparation is not the search's time
                t = time.perf_counter()
                v = prepared.verify(obs, start)
                seconds = time.perf_counter() - t
                err = metrics.add_or_adds(v.R, v.t, inst.R, inst.t, m.points, m.symmetric)
                row[name] = {
                    "error": err,
                    "ms": 1000 * seconds,
                    "score": v.score,
                    "margin": min(v.margin, 1e9),
                    "confident": v.confident,
                    "from_network": v.from_network,
                }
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


def _kept(r: dict, margin: float, score: float = -np.inf) -> bool:
    """Whether `network_first` would keep the network's search's pose at `margin`, and with
    it scoring at least `score`."""
    net = r["network"]
    return (
        net["confident"]
        and net["margin"] > margin
        and (net["margin"] < 1e9 or r["symmetric"])
        and net["score"] >= score
    )


def _tally(rows: list[dict], kept: list[bool]) -> dict:
    """What keeping the network's search's pose where `kept` would give: the share of full
    searches spared, the share of the kept poses within 2 cm and its 95% Wilson lower bound, and
    how many of them are wrong where the full search is right."""
    chosen = [r for r, k in zip(rows, kept, strict=True) if k]
    n, right = len(chosen), sum(r["network"]["error"] < THRESHOLD for r in chosen)
    return {
        "spared": n / len(rows),
        "within_2cm": right / n if n else float("nan"),
        "lower_bound": float(wilson_interval(right, n)[0]) if n else float("nan"),
        "made_wrong": sum(r["network"]["error"] >= THRESHOLD > r["full"]["error"] for r in chosen),
    }


def network_margins(rows: list[dict], margins: list[float]) -> list[dict]:
    """For each margin, `_tally` of the instances whose network-only search would stand under
    `VerifierConfig.network_first` with `network_margin` at it (confident, the margin above it
    and measured to another pose, or the object symmetric)."""
    return [{"margin": m, **_tally(rows, [_kept(r, m) for r in rows])} for m in margins]


def joint_gate(
    rows: list[dict], margins: list[float], scores: list[float], bound: float = 0.98
) -> dict:
    """The margin and score thresholds together that would spare the most full searches with
    the 95% Wilson lower bound of the kept poses within 2 cm at `bound` or more (the rule the
    confidence margin was chosen by), chosen on these rows; and the median time an object
    would take under it (the network's search alone where kept, both searches elsewhere)."""
    best, best_kept = {"spared": 0.0}, None
    for m in margins:
        for s in scores:
            kept = [_kept(r, m, s) for r in rows]
            tally = _tally(rows, kept)
            if tally["lower_bound"] >= bound and tally["spared"] > best["spared"]:
                best, best_kept = {"margin": float(m), "score": float(s), **tally}, kept
    if best_kept is not None:
        ms = [
            r["network"]["ms"] + (0 if k else r["full"]["ms"])
            for r, k in zip(rows, best_kept, strict=True)
        ]
        best["median_ms"] = float(np.median(ms))
    return best


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--data", type=Path, help="a BOP data set (or --rows)")
    p.add_argument("--split", default="val")
    p.add_argument("--images", type=int, default=40)
    p.add_argument("--rows", type=Path, help="this script's JSON: its rows again, not rerun")
    p.add_argument("--thresholds", type=float, nargs="+", default=[1.6, 1.8, 2.0, 2.2])
    p.add_argument(
        "--margins", type=float, nargs="+", default=[0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0, 1.2]
    )
    p.add_argument("--checkpoint", type=Path, help="a W-PoseNet checkpoint (default: shipped)")
    p.add_argument("--refiner", type=Path, help="its refiner (default: the shipped one's)")
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/verification_start.json"))
    args = p.parse_args(argv)
    if (args.data is None) == (args.rows is None):
        p.error("give --data (run the searches) or --rows (a run's JSON to report again)")
    if args.rows is not None:
        if args.rows.resolve() == args.out.resolve():
            p.error(f"--out {args.out} would overwrite the run it reports: name another --out")
        run = json.loads(args.rows.read_text())
        if run.get("benchmark") != "verification_start":
            p.error(f"{args.rows} is not this script's JSON (no rows to report)")
        meta = {k: run[k] for k in ("data", "split", "checkpoint", "machine")}
        rows = run["rows"]
    else:
        import torch

        torch.set_num_threads(1)
        rows = instances(args.data, args.split, args.images, args.checkpoint, args.refiner)
        meta = {
            "data": str(args.data),
            "split": args.split,
            "checkpoint": str(args.checkpoint or "shipped"),
            "machine": {"cpu": cpu_name(), "cores": os.cpu_count()},
        }
    result = report(rows, meta, args.thresholds, args.margins)
    write_json(args.out, result)
    return result


def report(rows: list[dict], meta: dict, thresholds: list[float], margins: list[float]) -> dict:
    """The summary of `rows`, printed, as the JSON to write."""
    summary = {
        name: {
            "within_2cm": float(np.mean([r[name]["error"] < THRESHOLD for r in rows])),
            "median_ms": float(np.median([r[name]["ms"] for r in rows])),
        }
        for name in ("network", "full", "network first")
    }
    gate_margins = list(np.round(np.arange(0.2, 1.25, 0.05), 2))
    gate_scores = list(np.round(np.arange(1.0, 2.55, 0.05), 2))
    result = {
        "benchmark": "verification_start",
        **meta,
        "instances": len(rows),
        "searches": summary,
        "gates": gates(rows, thresholds),
        "network_margins": network_margins(rows, margins),
        "joint_gate": joint_gate(rows, gate_margins, gate_scores),
        "rows": rows,
    }
    print(f"{meta['data']}/{meta['split']}: {len(rows)} instances, one thread")
    for name, s in summary.items():
        print(
            f"{name + ' search':22s} within 2 cm {100 * s['within_2cm']:5.1f}%, "
            f"median {s['median_ms']:.1f} ms an object"
        )
    if all("network_ms" in r for r in rows):  # runs before it was timed lack it
        network = float(np.median([r["network_ms"] for r in rows]))
        summary["network"]["pose_network_ms"] = network
        print(f"the pose network (W-PoseNet and its refiner): median {network:.1f} ms an object")
    spared = np.mean([r["network first"]["from_network"] for r in rows])
    print(f"network first: the full search spared for {100 * spared:.0f}% of the instances")
    for g in result["gates"]:
        print(
            f"trust the network at score >= {g['threshold']:.1f}: spares {100 * g['spared']:.0f}%"
            f" of the full searches, {g['made_wrong']} of those wrong where it was right"
        )
    for g in result["network_margins"]:
        print(
            f"network first, margin > {g['margin']:.1f}: spares {100 * g['spared']:.0f}%, "
            f"{100 * g['within_2cm']:.1f}% of those within 2 cm (lower bound "
            f"{100 * g['lower_bound']:.1f}%), {g['made_wrong']} wrong where the full one was right"
        )
    j = result["joint_gate"]
    if j["spared"] > 0:
        print(
            f"best gate on margin and score together (chosen on these rows): margin > "
            f"{j['margin']:.2f} and score >= {j['score']:.2f} spares {100 * j['spared']:.0f}% "
            f"({100 * j['within_2cm']:.1f}% within 2 cm, lower bound "
            f"{100 * j['lower_bound']:.1f}%); median {j['median_ms']:.1f} ms an object under it"
        )
    return result


if __name__ == "__main__":
    main()
