"""W-PoseNet's training step on the CPU: samples per second on one thread (the recipe runs one
training a core), batch 16, at the recipe's crop (64) and the default one (96), on random inputs
of the real sizes, and where a step's time goes (torch's profiler, by operator). With
`--curve DATA`, also the real trainer's loss over a short run for each seed (same seed, same
batches), to compare the loss per sample of two checkouts.

python benchmarks/bench_training.py [--threads 1] [--crops 64 96] [--steps 12]
    [--curve DATA --curve-steps 300 --curve-seeds 0 1] [--out benchmarks/results/training.json]

Before and after on one machine: run it once in each checkout, e.g. an older one with
`PYTHONPATH=OLD:OLD/benchmarks python benchmarks/bench_training.py --out ...`.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from bench_perception import random_batch  # noqa: E402
from report import median_ms, torch_machine, write_json  # noqa: E402

from perception.nn import registry  # noqa: E402
from perception.nn.encoder import EncoderConfig  # noqa: E402
from perception.training import pose_training  # noqa: E402
from perception.training.pose_training import pose_loss  # noqa: E402

N_OBJECTS = 21


def _step_fn(crop: int, batch: int, points: int, bf16: bool = False):
    torch.manual_seed(0)
    enc = EncoderConfig(crop=crop, n_points=points).__dict__
    net = registry.build("wposenet", {"n_objects": N_OBJECTS, "encoder": enc}).train()
    net = net.to(memory_format=torch.channels_last)
    opt = _optimizer(net)
    b = random_batch(batch, crop, points, N_OBJECTS)

    autocast = torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16)

    def step() -> float:
        with autocast:
            loss, _ = pose_loss("wposenet", net, b, {"lambda_dcm": 1.0})
        opt.zero_grad()
        loss.backward()
        opt.step()
        return loss.item()

    return step


def _optimizer(net: torch.nn.Module) -> torch.optim.Optimizer:
    """The trainer's own optimiser; checkouts from before it had one of its own used Adam."""
    make = getattr(pose_training, "optimizer", None)
    return make(net, 1e-3) if make else torch.optim.Adam(net.parameters(), 1e-3)


def rate(crop: int, batch: int, points: int, steps: int, bf16: bool = False) -> dict:
    ms = median_ms(_step_fn(crop, batch, points, bf16), steps, warmup=3)
    return {"step_ms": ms, "samples_per_s": batch / (ms / 1000)}


def where(crop: int, batch: int, points: int, top: int = 12) -> list[dict]:
    """The operators that take most of a step's CPU time (self time, over 4 steps)."""
    step = _step_fn(crop, batch, points)
    step()
    with torch.profiler.profile(activities=[torch.profiler.ProfilerActivity.CPU]) as prof:
        for _ in range(4):
            step()
    events = sorted(prof.key_averages(), key=lambda e: -e.self_cpu_time_total)
    total = sum(e.self_cpu_time_total for e in events)
    return [
        {"op": e.key, "share": e.self_cpu_time_total / total, "calls": e.count // 4}
        for e in events[:top]
    ]


def loss_curve(
    data: Path, steps: int, seed: int, threads: int, every: int = 20, bf16: bool = False
) -> list[dict]:
    """The real trainer's logged loss for `steps` steps of W-PoseNet at crop 64, batch 16."""
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [sys.executable, "-m", "perception.train", "--data", str(data), "--split", "train"]
        cmd += ["--val-split", "", "--model", "wposenet", "--crop", "64", "--batch", "16"]
        cmd += ["--steps", str(steps), "--seed", str(seed), "--threads", str(threads)]
        cmd += ["--log-every", str(every), "--eval-every", str(steps), "--quiet"]
        cmd += ["--bf16"] if bf16 else []
        subprocess.run([*cmd, "--out", f"{tmp}/run"], check=True, stdout=subprocess.DEVNULL)
        lines = Path(f"{tmp}/run/log.jsonl").read_text().splitlines()
    rows = [json.loads(line) for line in lines]
    return [
        {k: r[k] for k in ("step", "loss", "pr", "dcm", "samples_per_s") if k in r}
        for r in rows
        if r.get("kind") == "train"
    ]


def _curves(args: argparse.Namespace) -> dict:
    out = {}
    for seed in args.curve_seeds:
        rows = loss_curve(args.curve, args.curve_steps, seed, args.threads, bf16=args.bf16)
        tail = [r["loss"] for r in rows[len(rows) * 2 // 3 :]]
        out[str(seed)] = {"rows": rows, "last_third_mean_loss": float(np.mean(tail))}
        print(f"seed {seed}: mean loss over the last third {np.mean(tail):.4f}")
    return out


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument(
        "--crops", type=int, nargs="*", default=[64, 96], help="none: the loss curve alone"
    )
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--points", type=int, default=500)
    p.add_argument("--steps", type=int, default=12)
    p.add_argument(
        "--bf16", action="store_true", help="bf16 autocast, as `perception.train --bf16`"
    )
    p.add_argument("--curve", type=Path, help="a BOP data root with a train split")
    p.add_argument("--curve-steps", type=int, default=300)
    p.add_argument("--curve-seeds", type=int, nargs="+", default=[0, 1])
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/training.json"))
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.set_flush_denormal(True)
    rows = {c: rate(c, args.batch, args.points, args.steps, args.bf16) for c in args.crops}
    ops = where(args.crops[0], args.batch, args.points) if args.crops else []
    result = {
        "benchmark": "training",
        "threads": args.threads,
        "batch": args.batch,
        "points": args.points,
        "machine": torch_machine(),
        "precision": "bf16" if args.bf16 else "fp32",
        "wposenet_fp32" if not args.bf16 else "wposenet_bf16": {str(c): r for c, r in rows.items()},
        "profile_crop": args.crops[0] if args.crops else None,
        "profile": ops,
    }
    if args.curve is not None:
        result["curve"] = {"data": str(args.curve), "steps": args.curve_steps, **_curves(args)}
    print(f"machine: {result['machine']}, {args.threads} thread(s), batch {args.batch}")
    for c, r in rows.items():
        print(
            f"W-PoseNet {'bf16' if args.bf16 else 'fp32'}, crop {c}: {r['samples_per_s']:.1f} "
            f"samples/s ({r['step_ms']:.0f} ms)"
        )
    if ops:
        print(f"where a step goes (crop {args.crops[0]}, self CPU time):")
    for o in ops:
        print(f"  {o['op']:40s} {100 * o['share']:5.1f}%  {o['calls']:5d} calls/step")
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
