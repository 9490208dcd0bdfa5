"""W-PoseNet's training step on the CPU: samples per second on one thread (the recipe runs one
training a core), batch 16, at the recipe's crop (64) and the default one (96), on random inputs
of the real sizes, and where a step's time goes (torch's profiler, by operator).

python benchmarks/bench_training.py [--threads 1] [--crops 64 96] [--steps 12]
    [--out benchmarks/results/training.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402
from bench_perception import random_batch  # noqa: E402
from report import cpu_name, write_json  # noqa: E402

from perception.nn import registry  # noqa: E402
from perception.nn.encoder import EncoderConfig  # noqa: E402
from perception.training.pose_training import pose_loss  # noqa: E402

N_OBJECTS = 21


def _step_fn(crop: int, batch: int, points: int):
    torch.manual_seed(0)
    enc = EncoderConfig(crop=crop, n_points=points).__dict__
    net = registry.build("wposenet", {"n_objects": N_OBJECTS, "encoder": enc}).train()
    net = net.to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(net.parameters(), 1e-3)
    b = random_batch(batch, crop, points, N_OBJECTS)

    def step() -> float:
        loss, _ = pose_loss("wposenet", net, b, {"lambda_dcm": 1.0})
        opt.zero_grad()
        loss.backward()
        opt.step()
        return loss.item()

    return step


def rate(crop: int, batch: int, points: int, steps: int) -> dict:
    step = _step_fn(crop, batch, points)
    for _ in range(3):
        step()
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        step()
        times.append(time.perf_counter() - t)
    ms = 1000 * float(np.median(times))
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


def main(argv: list[str] | None = None) -> dict:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--threads", type=int, default=1)
    p.add_argument("--crops", type=int, nargs="+", default=[64, 96])
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--points", type=int, default=500)
    p.add_argument("--steps", type=int, default=12)
    p.add_argument("--out", type=Path, default=Path("benchmarks/results/training.json"))
    args = p.parse_args(argv)
    torch.set_num_threads(args.threads)
    torch.set_flush_denormal(True)
    rows = {c: rate(c, args.batch, args.points, args.steps) for c in args.crops}
    ops = where(args.crops[0], args.batch, args.points)
    result = {
        "benchmark": "training",
        "threads": args.threads,
        "batch": args.batch,
        "points": args.points,
        "machine": {
            "cpu": cpu_name(),
            "cores": os.cpu_count(),
            "torch": torch.__version__,
            "python": platform.python_version(),
        },
        "wposenet_fp32": {str(c): r for c, r in rows.items()},
        "profile_crop": args.crops[0],
        "profile": ops,
    }
    print(f"machine: {result['machine']}, {args.threads} thread(s), batch {args.batch}")
    for c, r in rows.items():
        print(
            f"W-PoseNet fp32, crop {c}: {r['samples_per_s']:.1f} samples/s ({r['step_ms']:.0f} ms)"
        )
    print(f"where a step goes (crop {args.crops[0]}, self CPU time):")
    for o in ops:
        print(f"  {o['op']:40s} {100 * o['share']:5.1f}%  {o['calls']:5d} calls/step")
    write_json(args.out, result)
    return result


if __name__ == "__main__":
    main()
