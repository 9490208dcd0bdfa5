"""The process group of a `torchrun` training (DDP), or a single process without one: e.g.
`torchrun --nproc-per-node 2 -m perception.train ...` runs two processes (gloo on a CPU)."""

from __future__ import annotations

import os

import numpy as np
import torch
import torch.distributed as dist


def setup(threads: int | None = None) -> tuple[torch.device, int, int]:
    """(device, rank, world size); joins the process group that `torchrun` describes. On a CPU
    each process takes `threads` threads, by default an equal share of the cores."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    rank = int(os.environ.get("RANK", "0"))
    if world > 1 and not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    if torch.cuda.is_available():
        local = int(os.environ.get("LOCAL_RANK", "0"))
        torch.cuda.set_device(local)
        return torch.device("cuda", local), rank, world
    torch.set_flush_denormal(True)  # denormals slow these networks 10-20x on a CPU
    torch.set_num_threads(threads or max(1, (os.cpu_count() or 1) // world))
    return torch.device("cpu"), rank, world


def any_rank(flag: bool, device: torch.device) -> bool:
    """True on every rank when `flag` is true on one: a time budget runs out at slightly
    different steps on each process, and a rank that stopped alone would leave the others
    waiting for its gradients forever."""
    if not (dist.is_available() and dist.is_initialized()):
        return flag
    t = torch.tensor([float(flag)], device=device)
    dist.all_reduce(t, op=dist.ReduceOp.MAX)
    return bool(t.item())


def from_rank0(values: np.ndarray, device: torch.device) -> np.ndarray:
    """Rank 0's `values` on every rank (float64, same shape on all), for what only rank 0
    computes, such as a validation's outcome."""
    if not (dist.is_available() and dist.is_initialized()):
        return values
    t = torch.as_tensor(np.asarray(values, np.float64), device=device).clone()
    dist.broadcast(t, src=0)
    return t.cpu().numpy()


def teardown() -> None:
    if dist.is_available() and dist.is_initialized():
        dist.destroy_process_group()
