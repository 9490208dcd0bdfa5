"""What a training run of the shared loop is told (`LoopConfig`), and the command-line options
that say it (`add_arguments`, `loop_config`): light, so that a trainer's command reads its
arguments before torch loads."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

from scenes.arguments import seed


@dataclass(frozen=True)
class LoopConfig:
    """What every training run has, whatever it trains."""

    out: Path  # the run folder: last.pt, best.pt, log.jsonl, curves.png, run.json
    steps: int  # optimisation steps in all; the cosine schedule ends there
    batch: int  # samples per step and process
    lr: float
    seed: int = 0
    time_budget: float | None = None  # seconds; stop (and save) once spent
    eval_every: int = 500
    # Steps between writes of last.pt alone (besides every evaluation's), so that a stopped
    # run loses at most this many steps; 0: at evaluations only.
    save_every: int = 100
    log_every: int = 25
    bf16: bool = False  # bf16 autocast (CPUs with AMX, GPUs)
    workers: int = 0  # DataLoader worker processes
    threads: int | None = None  # CPU threads per process (default: an equal share)
    quiet: bool = False
    # One part of a long run: stop at this step, the schedule still running to `steps`.
    stop_at: int | None = None
    # Where OUT holds no run: go on from these weights (the previous part's export, with its
    # step) with a new optimiser, its learning rate warmed up over `warmup` steps.
    continue_from: Path | None = None
    warmup: int = 200


def add_arguments(
    p: argparse.ArgumentParser, *, steps: int, batch: int, lr: float, eval_every: int
) -> None:
    """The loop's command-line options, with a trainer's defaults (for `loop_config`)."""
    p.add_argument("--steps", type=int, default=steps, help="optimisation steps in all")
    p.add_argument("--time-budget", type=float, default=None, help="stop after this many seconds")
    p.add_argument("--batch", type=int, default=batch, help="samples per step and process")
    p.add_argument("--lr", type=float, default=lr)
    p.add_argument("--eval-every", type=int, default=eval_every)
    p.add_argument(
        "--save-every",
        type=int,
        default=LoopConfig.save_every,
        help="steps between writes of last.pt besides the evaluations' (0: at evaluations only)",
    )
    p.add_argument("--log-every", type=int, default=25)
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--bf16", action="store_true", help="bf16 autocast (CPUs with AMX, GPUs)")
    p.add_argument("--workers", type=int, default=0, help="DataLoader worker processes")
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="CPU threads per process (default: the cores shared among the processes)",
    )
    p.add_argument("--quiet", action="store_true")
    p.add_argument(
        "--stop-at",
        type=int,
        default=None,
        help="end this part of the run at this step; the schedule still runs to --steps",
    )
    p.add_argument(
        "--continue-from",
        type=Path,
        default=None,
        help="where OUT holds no run, go on from these exported weights at their step (the "
        "previous part of a split run), with a new optimiser",
    )
    p.add_argument(
        "--warmup",
        type=int,
        default=LoopConfig.warmup,
        help="warm-up steps after --continue-from",
    )


def loop_config(options: Mapping[str, Any]) -> LoopConfig:
    """The LoopConfig that the options of `add_arguments` (and `out`) describe."""
    return LoopConfig(**{f.name: options[f.name] for f in fields(LoopConfig)})
