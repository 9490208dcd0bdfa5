"""Train W-PoseNet, the DenseFusion baseline, or the refiner on a frozen estimator.

    python -m perception.train --data DIR --out RUN [--model wposenet|densefusion]
        [--pair-encoding lrbp|els|con] [--no-dcm] [--lambda-dcm 1.0] [--width 0.5]
        [--crop 96] [--points 500] [--steps 12000] [--time-budget SECONDS]
    python -m perception.train --data DIR --out RUN_REF --stage refiner --estimator RUN/best.pt

Checkpoints (RUN/last.pt, RUN/best.pt) are written atomically; rerunning the same command
resumes from RUN/last.pt. Logs go to RUN/log.jsonl, curves to RUN/curves.png. CPU by
default, a GPU when present; several GPUs with `torchrun --nproc-per-node N -m perception.train`.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, DistributedSampler, RandomSampler

from perception import checkpoint, distributed, losses, metrics, models, predict
from perception.dataset import Augmentation, CropConfig, PoseDataset
from perception.nn.encoder import EncoderConfig
from perception.nn.rotation import quaternion_to_matrix
from perception.run_log import RunLog


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="python -m perception.train", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True, help="BOP dataset root")
    p.add_argument("--out", type=Path, required=True, help="run folder")
    p.add_argument("--split", default="train")
    p.add_argument("--val-split", default="val", help="for choosing checkpoints ('' for none)")
    p.add_argument("--stage", choices=("estimator", "refiner"), default="estimator")
    p.add_argument("--model", choices=models.ESTIMATORS, default="wposenet")
    p.add_argument("--estimator", type=Path, help="frozen estimator checkpoint (--stage refiner)")
    p.add_argument("--pair-encoding", choices=("lrbp", "els", "con"), default="lrbp")
    p.add_argument("--no-dcm", action="store_true", help="train without the DCM loss")
    p.add_argument("--lambda-dcm", type=float, default=1.0)
    p.add_argument("--width", type=float, default=0.5, help="ResNet-18 width multiplier")
    p.add_argument("--crop", type=int, default=96)
    p.add_argument("--points", type=int, default=500)
    p.add_argument("--model-points", type=int, default=500)
    p.add_argument("--refine-iterations", type=int, default=2)
    p.add_argument("--objects", type=int, nargs="*", help="BOP obj_ids (default: all)")
    p.add_argument("--batch", type=int, default=16)
    p.add_argument("--lr", type=float, default=1e-3)
    p.add_argument("--steps", type=int, default=12000, help="optimisation steps in all")
    p.add_argument("--time-budget", type=float, default=None, help="stop after this many seconds")
    p.add_argument("--eval-every", type=int, default=500)
    p.add_argument("--val-samples", type=int, default=400)
    p.add_argument("--log-every", type=int, default=25)
    p.add_argument("--bf16", action="store_true", help="bf16 autocast (CPUs with AMX, GPUs)")
    p.add_argument("--workers", type=int, default=0, help="DataLoader worker processes")
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="CPU threads (default: the cores shared among the processes)",
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--cache", type=Path, default=None, help="where decoded crops are kept")
    p.add_argument("--quiet", action="store_true")
    return p


def _to(batch: dict, device) -> dict:
    return {k: v.to(device, non_blocking=True) for k, v in batch.items()}


# --- configuration ------------------------------------------------------------------------


def _run_config(args, objects: list[dict]) -> dict:
    enc = EncoderConfig(width=args.width, crop=args.crop, n_points=args.points)
    n = len(objects)
    if args.stage == "refiner":
        arch = "refiner"
        cfg = models.ARCHITECTURES[arch][1](n_objects=n, d_rgb=enc.d_rgb)
    elif args.model == "wposenet":
        arch = "wposenet"
        cfg = models.ARCHITECTURES[arch][1](
            n_objects=n, encoder=enc, pair_encoding=args.pair_encoding, dcm=not args.no_dcm
        )
    else:
        arch = "densefusion"
        cfg = models.ARCHITECTURES[arch][1](n_objects=n, encoder=enc)
    return {
        "architecture": arch,
        "config": models.config_to_dict(cfg),
        "train": {
            "lambda_dcm": args.lambda_dcm,
            "lr": args.lr,
            "batch": args.batch,
            "steps": args.steps,
            "seed": args.seed,
            "crop": args.crop,
            "points": args.points,
            "model_points": args.model_points,
            "refine_iterations": args.refine_iterations,
            "bf16": args.bf16,
            "data": str(args.data),
            "split": args.split,
            "estimator": str(args.estimator) if args.estimator else None,
        },
        "objects": objects,
    }


def _loss(
    arch: str, net, batch: dict, train_cfg: dict, estimator=None
) -> tuple[torch.Tensor, dict]:
    sym = batch["symmetric"]
    if arch == "wposenet":
        quat, trans, canon, _ = net(batch["rgb"], batch["points"], batch["choose"], batch["obj"])
        R = quaternion_to_matrix(quat.float())
        pr = losses.point_matching(R, trans.float(), batch["model_points"], batch["target"], sym)
        loss, parts = pr.mean(), {"pr": float(pr.mean().detach())}
        if canon is not None:
            d = losses.dcm(canon.float(), batch["canonical"])
            loss = loss + train_cfg["lambda_dcm"] * d.mean()
            parts["dcm"] = float(d.mean().detach())
        return loss, parts
    if arch == "densefusion":
        quat, trans, conf, _ = net(batch["rgb"], batch["points"], batch["choose"], batch["obj"])
        R = quaternion_to_matrix(quat.float())
        loss, dists = losses.densefusion_confidence(
            R, trans.float(), conf.float(), batch["model_points"], batch["target"], sym
        )
        return loss.mean(), {"dis": float(dists.mean().detach())}
    with torch.no_grad():
        R, t, _, emb = predict.estimate(estimator, batch)
    total, parts = 0.0, {}
    for k in range(train_cfg["refine_iterations"]):
        # Each iteration learns to correct the pose it is given (DenseFusion's scheme).
        ((R, t),) = net(
            batch["points"],
            emb.float().detach(),
            batch["obj"],
            R.detach(),
            t.detach(),
            iterations=1,
        )
        pm = losses.point_matching(R, t, batch["model_points"], batch["target"], sym).mean()
        total = total + pm
        parts[f"it{k + 1}"] = float(pm.detach())
    return total, parts


@torch.no_grad()
def validate(
    arch: str, net, loader, device, train_cfg: dict, estimator=None, max_samples: int = 400
) -> dict:
    """ADD(S) AUC and share under 2 cm on up to max_samples validation instances."""
    was_training = net.training
    net.eval()
    errors = []
    for batch in loader:
        batch = _to(batch, device)
        if arch == "refiner":
            R, t, _, emb = predict.estimate(estimator, batch)
            R, t = predict.refine(net, batch, emb, R, t, train_cfg["refine_iterations"])
        else:
            R, t, _, _ = predict.estimate(net, batch)
        e = losses.point_matching(R, t, batch["model_points"], batch["target"], batch["symmetric"])
        errors.extend(e.cpu().numpy().tolist())
        if len(errors) >= max_samples:
            break
    net.train(was_training)
    errors = np.asarray(errors)
    return {
        "add_s_auc": 100 * metrics.auc(errors),
        "under_2cm": 100 * metrics.share_below(errors, 0.02),
        "n": len(errors),
    }


def plot_curves(history: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    train = [h for h in history if h["kind"] == "train"]
    val = [h for h in history if h["kind"] == "val"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    if train:
        a.plot([h["step"] for h in train], [h["loss"] for h in train], lw=1)
    a.set(xlabel="step", ylabel="training loss", yscale="log", title="loss")
    if val:
        b.plot([h["step"] for h in val], [h["add_s_auc"] for h in val], "o-", label="ADD(S) AUC")
        b.plot([h["step"] for h in val], [h["under_2cm"] for h in val], "s-", label="< 2 cm")
        b.legend()
    b.set(xlabel="step", ylabel="%", title="validation accuracy", ylim=(0, 100))
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, path)


def _objects(data: Path, ids: list[int] | None) -> list[dict]:
    from perception.bop import read_models

    models_ = read_models(data, n_points=8)
    ids = ids or sorted(models_)
    unknown = [i for i in ids if i not in models_]
    if unknown:
        raise SystemExit(f"error: objects {unknown} are not in {data}/models")
    return [{"id": i, "name": models_[i].name, "symmetric": models_[i].symmetric} for i in ids]


def train(args) -> dict:
    device, rank, world = distributed.setup(args.threads)
    torch.manual_seed(args.seed + rank)
    out: Path = args.out
    objects = _objects(args.data, args.objects)
    run = _run_config(args, objects)
    arch, train_cfg = run["architecture"], run["train"]
    last = out / "last.pt"
    state = None
    if last.exists():
        state = checkpoint.load(last)
        if (state["architecture"], state["config"], state["objects"]) != (
            arch,
            run["config"],
            objects,
        ):
            raise SystemExit(
                f"error: {out} holds a run with another configuration "
                f"({state['architecture']}); use another --out to keep both"
            )
    estimator = None
    if arch == "refiner":
        if args.estimator is None:
            raise SystemExit("error: --stage refiner needs --estimator CHECKPOINT")
        est = checkpoint.load(args.estimator, models.ESTIMATORS)
        if est["objects"] != objects:
            raise SystemExit("error: the estimator was trained on another object set")
        estimator = models.build(est["architecture"], est["config"]).to(device)
        estimator.load_state_dict(est["model"])
        estimator.eval().requires_grad_(False)

    net = models.build(arch, run["config"]).to(device)
    if device.type == "cpu":
        net = net.to(memory_format=torch.channels_last)
    opt = torch.optim.Adam(net.parameters(), lr=args.lr)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: 0.5 * (1 + math.cos(math.pi * min(s, args.steps) / args.steps))
    )
    step, log = 0, RunLog(out)
    if state is not None:
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        step = state["step"]
        log = RunLog(out, state["history"], state.get("best", -1.0))
    ddp = torch.nn.parallel.DistributedDataParallel(net) if world > 1 else net

    crop = CropConfig(crop=args.crop)
    ids = [o["id"] for o in objects]
    ds = PoseDataset(
        args.data,
        args.split,
        ids,
        crop,
        args.points,
        args.model_points,
        Augmentation(),
        args.seed,
        args.cache,
        progress=rank == 0 and not args.quiet,
    )
    if len(ds) < args.batch:
        raise SystemExit(
            f"error: {args.data}/{args.split} has {len(ds)} usable instances, "
            f"fewer than one batch of {args.batch}"
        )
    val_loader = None
    if args.val_split and (args.data / args.val_split).is_dir() and rank == 0:
        val_ds = PoseDataset(
            args.data,
            args.val_split,
            ids,
            crop,
            args.points,
            args.model_points,
            Augmentation.none(),
            args.seed,
            args.cache,
            progress=not args.quiet,
        )
        val_loader = DataLoader(val_ds, batch_size=args.batch, shuffle=False)

    def save(name: str) -> None:
        checkpoint.save(
            out / name,
            {
                **run,
                "model": net.state_dict(),
                "optimizer": opt.state_dict(),
                "scheduler": sched.state_dict(),
                "step": step,
                "history": log.history,
                "best": log.best,
            },
        )

    out.mkdir(parents=True, exist_ok=True)
    if rank == 0:
        (out / "run.json").write_text(json.dumps(run, indent=1))
    start, seen, epoch = time.perf_counter(), 0, step // max(1, len(ds) // args.batch)
    autocast = torch.autocast(device.type, dtype=torch.bfloat16, enabled=args.bf16)
    net.train()
    done = step >= args.steps
    while not done:
        ds.set_epoch(epoch)
        sampler = (
            DistributedSampler(ds, seed=args.seed)
            if world > 1
            else RandomSampler(ds, generator=torch.Generator().manual_seed(args.seed + epoch))
        )
        if world > 1:
            sampler.set_epoch(epoch)
        loader = DataLoader(
            ds,
            batch_size=args.batch,
            sampler=sampler,
            drop_last=True,
            num_workers=args.workers,
            persistent_workers=False,
        )
        for batch in loader:
            batch = _to(batch, device)
            with autocast:
                loss, parts = _loss(arch, ddp, batch, train_cfg, estimator)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            step += 1
            seen += args.batch * world
            elapsed = time.perf_counter() - start
            if rank == 0 and step % args.log_every == 0:
                rate = seen / elapsed
                eta = (args.steps - step) * args.batch * world / max(rate, 1e-9)
                entry = {
                    "kind": "train",
                    "step": step,
                    "loss": float(loss.detach()),
                    **parts,
                    "lr": sched.get_last_lr()[0],
                    "samples_per_s": rate,
                }
                log.add(entry)
                if not args.quiet:
                    print(
                        f"step {step}/{args.steps} loss {float(loss.detach()):.4f} "
                        + " ".join(f"{k} {v:.4f}" for k, v in parts.items())
                        + f" | {rate:.1f} samples/s, ETA {eta / 60:.1f} min",
                        flush=True,
                    )
            budget_out = args.time_budget is not None and elapsed > args.time_budget
            done = step >= args.steps or distributed.any_rank(budget_out, device)
            if rank == 0 and (step % args.eval_every == 0 or done):
                score = None
                if val_loader is not None:
                    v = validate(
                        arch, net, val_loader, device, train_cfg, estimator, args.val_samples
                    )
                    log.add({"kind": "val", "step": step, **v})
                    if not args.quiet:
                        print(
                            f"validation at step {step}: ADD(S) AUC {v['add_s_auc']:.1f}, "
                            f"< 2 cm {v['under_2cm']:.1f}% ({v['n']} instances)",
                            flush=True,
                        )
                    score = v["add_s_auc"]
                log.checkpoint(save, score)
                plot_curves(log.history, out / "curves.png")
            if done:
                break
        epoch += 1
    distributed.teardown()
    return {"step": step, "best": log.best, "history": log.history}


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    if args.crop % 8:
        print(f"error: --crop must be a multiple of 8, got {args.crop}", file=sys.stderr)
        return 2
    try:
        train(args)
    except (checkpoint.CheckpointError, FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
