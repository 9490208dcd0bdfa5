"""The training loop both trainers share: resume, cosine schedule, seeded samplers, DDP, a time
budget, progress with rate and ETA, validation and atomic checkpoints, curves.

A trainer is a `TrainingTask` (its network, data, loss and validation); `train(task, cfg)`
runs it. Under `torchrun` every process runs the loop; rank 0 validates, logs and saves.
"""

from __future__ import annotations

import json
import math
import time
from abc import ABC, abstractmethod
from dataclasses import dataclass
from pathlib import Path

import torch
from torch.utils.data import DataLoader, Dataset, DistributedSampler, RandomSampler

from perception.errors import TrainingError
from perception.nn import checkpoint
from perception.training import distributed
from perception.training.loop_config import LoopConfig
from perception.training.run_log import RunLog


class TrainingTask(ABC):
    """One trainer's part: what to train on and how to score it."""

    unit = "samples"  # what a batch holds, for the progress line

    def setup(self, device: torch.device, rank: int, world: int) -> None:  # noqa: B027
        """Called once the process group exists, before anything else."""

    @abstractmethod
    def run_config(self) -> dict:
        """The run's identity ({"architecture", "config", "objects", "train"}): a resumed run
        must have the same architecture, configuration and objects."""

    @abstractmethod
    def network(self, device: torch.device) -> torch.nn.Module: ...

    @abstractmethod
    def optimizer(self, net: torch.nn.Module, lr: float) -> torch.optim.Optimizer: ...

    @abstractmethod
    def train_data(self, rank: int) -> Dataset:
        """A data set with `set_epoch(epoch)` (its augmentation is seeded by it)."""

    @abstractmethod
    def loss(self, model: torch.nn.Module, batch) -> tuple[torch.Tensor, dict[str, float]]: ...

    def begin_step(self, step: int) -> None:  # noqa: B027
        """Called before each step's loss with the number of steps already taken (a loss that
        changes over training reads it here)."""

    def same_run(self, state: dict, run: dict) -> bool:
        return (state["architecture"], state["config"], state["objects"]) == (
            run["architecture"],
            run["config"],
            run["objects"],
        )

    def validate(self, net: torch.nn.Module, device: torch.device) -> tuple[dict, float] | None:
        """(metrics, score to choose best.pt by), or None without validation data."""
        return None

    def describe(self, step: int, metrics: dict) -> str:
        return f"validation at step {step}: {metrics}"

    def after_validation(self, metrics: dict | None, device: torch.device, world: int) -> None:  # noqa: B027
        """Called on every rank at each validation step (`metrics` None but on rank 0)."""

    def extra_state(self) -> dict:
        return {}

    def load_extra_state(self, state: dict) -> None:  # noqa: B027
        pass

    @abstractmethod
    def plot(self, history: list[dict], path: Path) -> None: ...


def to_device(batch, device: torch.device):
    if isinstance(batch, dict):
        return {k: v.to(device, non_blocking=True) for k, v in batch.items()}
    return type(batch)(v.to(device, non_blocking=True) for v in batch)


def cosine_factor(step: int, steps: int, since: int | None = None, warmup: int = 0) -> float:
    """The learning rate's factor at `step`: (1 + cos(pi step / steps)) / 2, held at 0 after
    `steps`, times a linear warm-up over the `warmup` steps after `since` (a new optimiser's
    start part-way through the schedule)."""
    f = 0.5 * (1 + math.cos(math.pi * min(step, steps) / steps))
    if since is not None and warmup > 0:
        f *= min(1.0, (step - since + 1) / warmup)
    return f


@dataclass
class _State:
    """The run's moving parts, one object so that `save` and the steps share them."""

    task: TrainingTask
    cfg: LoopConfig
    run: dict
    net: torch.nn.Module
    opt: torch.optim.Optimizer
    log: RunLog
    step: int = 0
    since: int | None = None  # the step its optimiser started at, if not 0 (--continue-from)

    def set_lr(self) -> None:
        lr = self.cfg.lr * cosine_factor(self.step, self.cfg.steps, self.since, self.cfg.warmup)
        for group in self.opt.param_groups:
            group["lr"] = lr

    def save(self, name: str) -> None:
        checkpoint.save(
            self.cfg.out / name,
            {
                **self.run,
                "model": self.net.state_dict(),
                "optimizer": self.opt.state_dict(),
                "step": self.step,
                "since": self.since,
                # torch's global generator, so that a resumed run draws what this one would
                "rng": torch.get_rng_state(),
                "history": self.log.history,
                "best": self.log.best,
                **self.task.extra_state(),
            },
        )


def _start(task: TrainingTask, cfg: LoopConfig, device: torch.device) -> _State:
    """The network and optimiser, resumed from OUT/last.pt when it exists, else going on from
    `cfg.continue_from`'s weights when given."""
    run = task.run_config()
    net = task.network(device)
    opt = task.optimizer(net, cfg.lr)
    state = _State(task, cfg, run, net, opt, RunLog(cfg.out))
    last = cfg.out / "last.pt"
    init = checkpoint.load(cfg.continue_from) if cfg.continue_from is not None else None
    if init is not None and not task.same_run(init, run):
        raise TrainingError(
            f"--continue-from {cfg.continue_from} holds a {init['architecture']} network of "
            "another configuration or object set than this run: pass the previous part of "
            "this same run"
        )
    if last.exists():
        saved = checkpoint.load(last)
        if not task.same_run(saved, run):
            raise TrainingError(
                f"{cfg.out} holds a run with another configuration ({saved['architecture']}); "
                "use another --out to keep both"
            )
        if init is not None and init.get("step", 0) > saved["step"]:
            raise TrainingError(
                f"{last} is at step {saved['step']}, behind --continue-from "
                f"{cfg.continue_from} at step {init['step']}: move {cfg.out} away to go on "
                "from the exported weights"
            )
        net.load_state_dict(saved["model"])
        opt.load_state_dict(saved["optimizer"])
        state.step, state.since = saved["step"], saved.get("since")
        if "rng" in saved:
            torch.set_rng_state(saved["rng"])
        state.log = RunLog(cfg.out, saved["history"], saved.get("best", -1.0))
        task.load_extra_state(saved)
    elif init is not None:
        net.load_state_dict(init["model"])  # half-precision exports load into fp32
        state.step = state.since = int(init.get("step", 0))
        state.log = RunLog(cfg.out, init.get("history", []))
    return state


def _sampler(ds: Dataset, cfg: LoopConfig, epoch: int, world: int, start: int = 0):
    """The epoch's shuffled order (this process's share of it under DDP), from its `start`-th
    sample: a run resumed part-way through an epoch takes the samples the run it resumes would
    have taken next, not the epoch's first again."""
    if world > 1:
        sampler = DistributedSampler(ds, seed=cfg.seed)
        sampler.set_epoch(epoch)
    else:
        sampler = RandomSampler(ds, generator=torch.Generator().manual_seed(cfg.seed + epoch))
    return list(sampler)[start:] if start else sampler


class _Progress:
    """Rate and ETA lines, logged to the run's history."""

    def __init__(self, cfg: LoopConfig, unit: str, world: int):
        self.cfg, self.unit, self.world = cfg, unit, world
        self.start, self.seen = time.perf_counter(), 0

    @property
    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def step(self, st: _State, loss: torch.Tensor, parts: dict[str, float]) -> None:
        self.seen += self.cfg.batch * self.world
        if st.step % self.cfg.log_every:
            return
        rate = self.seen / self.elapsed
        st.log.add(
            {
                "kind": "train",
                "step": st.step,
                "loss": float(loss.detach()),
                **parts,
                "lr": st.opt.param_groups[0]["lr"],
                f"{self.unit}_per_s": rate,
            }
        )
        if not self.cfg.quiet:
            end = _end(self.cfg)
            eta = (end - st.step) * self.cfg.batch * self.world / max(rate, 1e-9)
            print(
                f"step {st.step}/{end} loss {float(loss.detach()):.4f} "
                + "".join(f"{k} {v:.4f} " for k, v in parts.items())
                + f"| {rate:.1f} {self.unit}/s, ETA {eta / 60:.1f} min",
                flush=True,
            )


def _evaluate(st: _State, device: torch.device, rank: int, world: int) -> None:
    """Validate on rank 0, let the task act on the outcome on every rank (what it keeps goes
    into the checkpoint), then checkpoint on rank 0."""
    metrics = score = None
    if rank == 0:
        result = st.task.validate(st.net, device)
        if result is not None:
            metrics, score = result
            st.log.add({"kind": "val", "step": st.step, **metrics})
            if not st.cfg.quiet:
                print(st.task.describe(st.step, metrics), flush=True)
    st.task.after_validation(metrics, device, world)
    if rank == 0:
        st.log.checkpoint(st.save, score)
        st.task.plot(st.log.history, st.cfg.out / "curves.png")


def _end(cfg: LoopConfig) -> int:
    """The step this invocation ends at: the run's last, or its part's."""
    return cfg.steps if cfg.stop_at is None else min(cfg.steps, cfg.stop_at)


def train(task: TrainingTask, cfg: LoopConfig) -> dict:
    """Run `task` to `cfg.steps` steps (or `cfg.stop_at`) or its time budget; returns the step
    reached, the best validation score and the history."""
    if cfg.steps < 1 or cfg.batch < 1:
        raise TrainingError(f"steps and batch must be at least 1, got {cfg.steps}, {cfg.batch}")
    if cfg.stop_at is not None and cfg.stop_at < 1:
        raise TrainingError(f"--stop-at must be a step of the run, got {cfg.stop_at}")
    device, rank, world = distributed.setup(cfg.threads)
    torch.manual_seed(cfg.seed + rank)
    task.setup(device, rank, world)
    st = _start(task, cfg, device)
    if rank == 0:  # the one process that logs
        st.log.restart()
    model = torch.nn.parallel.DistributedDataParallel(st.net) if world > 1 else st.net
    ds = task.train_data(rank)
    if len(ds) < cfg.batch:
        raise TrainingError(f"{len(ds)} training samples, fewer than one batch of {cfg.batch}")
    cfg.out.mkdir(parents=True, exist_ok=True)
    if rank == 0:
        (cfg.out / "run.json").write_text(json.dumps(st.run, indent=1))
    progress = _Progress(cfg, task.unit, world)
    # A resumed run goes on where it stopped: in its epoch, past the batches already taken.
    per_epoch = max(1, len(ds) // (cfg.batch * world))
    epoch, taken = divmod(st.step, per_epoch)
    autocast = torch.autocast(device.type, dtype=torch.bfloat16, enabled=cfg.bf16)
    st.net.train()
    done = st.step >= _end(cfg)
    while not done:
        ds.set_epoch(epoch)
        loader = DataLoader(
            ds,
            batch_size=cfg.batch,
            sampler=_sampler(ds, cfg, epoch, world, taken * cfg.batch),
            drop_last=True,
            num_workers=cfg.workers,
            # its own generator: making the loader draws nothing from torch's global one
            generator=torch.Generator().manual_seed(cfg.seed + epoch),
        )
        taken = 0
        for batch in loader:
            task.begin_step(st.step)
            st.set_lr()
            with autocast:
                loss, parts = task.loss(model, to_device(batch, device))
            st.opt.zero_grad(set_to_none=True)
            loss.backward()
            st.opt.step()
            st.step += 1
            if rank == 0:
                progress.step(st, loss, parts)
            over = cfg.time_budget is not None and progress.elapsed > cfg.time_budget
            done = st.step >= _end(cfg) or distributed.any_rank(over, device)
            if st.step % cfg.eval_every == 0 or done:
                _evaluate(st, device, rank, world)
            elif rank == 0 and cfg.save_every and st.step % cfg.save_every == 0:
                st.save("last.pt")
            if done:
                break
        epoch += 1
    distributed.teardown()
    return {"step": st.step, "best": st.log.best, "history": st.log.history}
