"""Train the segmentation network on a rendered BOP dataset; resumable, with progress and curves.

    python -m perception.segmentation.train --data DIR --out RUN [--steps 4000] [--time-budget S]
        [--rgb-only] [--bf16] [--crop H W] [--hard-classes]
        [--subpixel-head | --fine-head]

RUN/last.pt and RUN/best.pt (by validation mean IoU) are written atomically; the same
command resumes from RUN/last.pt. RUN/log.jsonl holds the log, RUN/curves.png the curves.
Under `torchrun --nproc-per-node N` it trains data-parallel (DDP), each process on `--batch`
images.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader, DistributedSampler, RandomSampler

from perception import checkpoint, distributed
from perception.bop import read_models
from perception.run_log import RunLog
from perception.segmentation.data import SegmentationData, hard_class_weights
from perception.segmentation.net import SegNet, SegNetConfig


def segmentation_loss(
    logits: torch.Tensor, target: torch.Tensor, background_weight: float = 0.25
) -> torch.Tensor:
    """Cross-entropy with the background down-weighted, plus a soft Dice term over the object
    classes present: objects cover a few percent of the image, and plain cross-entropy is then
    content to call everything background.

    Dice_k = 1 - (2 sum_i p_ik [y_i = k] + 1) / (sum_i p_ik + |{i : y_i = k}| + 1), averaged over
    the object classes k present in the batch; the overlap is gathered at each pixel's target
    class rather than through a one-hot tensor of the logits' size, which cost half a training
    step on the CPU.
    """
    n = logits.shape[1]
    weight = torch.ones(n, device=logits.device, dtype=logits.dtype)
    weight[0] = background_weight
    logp = torch.log_softmax(logits, dim=1)
    ce = F.nll_loss(logp, target, weight=weight)
    prob = logp.exp()
    t = target.reshape(-1)
    at_target = prob.gather(1, target[:, None]).reshape(-1)
    inter = torch.zeros(n, device=prob.device, dtype=prob.dtype).index_add(0, t, at_target)
    count = torch.bincount(t, minlength=n).to(prob.dtype)
    total = prob.sum(dim=(0, 2, 3)) + count
    present = count > 0
    present[0] = False
    dice = 1 - (2 * inter[present] + 1) / (total[present] + 1)
    return ce + (dice.mean() if present.any() else 0.0)


def confusion(pred: torch.Tensor, target: torch.Tensor, n: int) -> np.ndarray:
    idx = (target.reshape(-1) * n + pred.reshape(-1)).cpu().numpy()
    return np.bincount(idx, minlength=n * n).reshape(n, n)


def iou_from_confusion(conf: np.ndarray) -> np.ndarray:
    """Per-class IoU = TP / (TP + FP + FN); NaN for classes that never occur."""
    tp = np.diag(conf).astype(float)
    denom = conf.sum(0) + conf.sum(1) - tp
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(denom > 0, tp / denom, np.nan)


@torch.no_grad()
def validate(net: SegNet, loader, n_classes: int, device) -> dict:
    was = net.training
    net.eval()
    conf = np.zeros((n_classes, n_classes), np.int64)
    for x, y in loader:
        conf += confusion(net(x.to(device)).argmax(1), y.to(device), n_classes)
    net.train(was)
    iou = iou_from_confusion(conf)
    return {
        "miou": float(np.nanmean(iou[1:])),
        "background_iou": float(iou[0]),
        "per_class_iou": [None if np.isnan(v) else float(v) for v in iou],
    }


def plot(history: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tr = [h for h in history if h["kind"] == "train"]
    va = [h for h in history if h["kind"] == "val"]
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    a.plot([h["step"] for h in tr], [h["loss"] for h in tr])
    a.set(xlabel="step", ylabel="weighted cross-entropy + Dice", yscale="log", title="loss")
    b.plot([h["step"] for h in va], [100 * h["miou"] for h in va], "o-")
    b.set(xlabel="step", ylabel="mean IoU (%)", ylim=(0, 100), title="validation")
    fig.tight_layout()
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=100)
    plt.close(fig)
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(
        prog="python -m perception.segmentation.train", description=__doc__.splitlines()[0]
    )
    p.add_argument("--data", type=Path, required=True)
    p.add_argument("--out", type=Path, required=True)
    p.add_argument("--split", default="train")
    p.add_argument("--val-split", default="val")
    p.add_argument("--steps", type=int, default=4000)
    p.add_argument("--time-budget", type=float, default=None, help="seconds")
    p.add_argument("--batch", type=int, default=8, help="images per step and process")
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--eval-every", type=int, default=250)
    p.add_argument("--log-every", type=int, default=25)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--rgb-only", action="store_true", help="colour alone, without the depth channel"
    )
    p.add_argument(
        "--crop",
        type=int,
        nargs=2,
        metavar=("H", "W"),
        default=None,
        help="train on object-centred windows of this size (at the network's scale)",
    )
    p.add_argument(
        "--hard-classes",
        action="store_true",
        help="with --crop: centre windows more often on the objects with the lowest "
        "validation IoU (half the windows; updated at every validation)",
    )
    p.add_argument(
        "--subpixel-head",
        action="store_true",
        help="logits for 2x2 sub-pixels of each stem pixel (pixel shuffle): the network's "
        "input resolution at almost no cost (thin objects)",
    )
    p.add_argument(
        "--fine-head",
        action="store_true",
        help="logits at the network's input resolution, not a quarter of it (thin objects)",
    )
    p.add_argument("--bf16", action="store_true", help="bf16 autocast (CPUs with AMX, GPUs)")
    p.add_argument(
        "--threads",
        type=int,
        default=None,
        help="CPU threads per process (default: the cores shared among the processes)",
    )
    p.add_argument("--quiet", action="store_true")
    args = p.parse_args(argv)
    device, rank, world = distributed.setup(args.threads)
    torch.manual_seed(args.seed)
    quiet = args.quiet or rank != 0
    models = read_models(args.data, n_points=8)
    class_ids = sorted(models)
    objects = [
        {"id": i, "name": models[i].name, "symmetric": models[i].symmetric} for i in class_ids
    ]
    cfg = SegNetConfig(
        n_classes=len(class_ids) + 1,
        depth=not args.rgb_only,
        fine_head=args.fine_head,
        subpixel_head=args.subpixel_head,
    )
    run = {
        "architecture": SegNet.architecture,
        "config": asdict(cfg),
        "objects": objects,
        "train": {
            "data": str(args.data),
            "split": args.split,
            "steps": args.steps,
            "batch": args.batch,
            "processes": world,
            "lr": args.lr,
            "seed": args.seed,
            "bf16": args.bf16,
            "crop": args.crop,
            "hard_classes": args.hard_classes,
        },
    }
    net = SegNet(cfg).to(device)
    opt = torch.optim.AdamW(net.parameters(), lr=args.lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: 0.5 * (1 + math.cos(math.pi * min(s, args.steps) / args.steps))
    )
    step, log, class_weights = 0, RunLog(args.out), None
    last = args.out / "last.pt"
    if last.exists():
        state = checkpoint.load(last, SegNet.architecture)
        if (SegNetConfig.from_dict(state["config"]), state["objects"]) != (cfg, objects):
            print(f"error: {args.out} holds a run with another configuration", file=sys.stderr)
            return 2
        net.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        sched.load_state_dict(state["scheduler"])
        step = state["step"]
        class_weights = state.get("class_weights")
        log = RunLog(args.out, state["history"], state["best"])
    model = torch.nn.parallel.DistributedDataParallel(net) if world > 1 else net
    ds = SegmentationData(
        args.data,
        args.split,
        class_ids,
        cfg.input_scale,
        True,
        args.seed,
        progress=not quiet,
        depth=cfg.depth,
        crop=tuple(args.crop) if args.crop else None,
    )
    if args.hard_classes and not args.crop:
        print("error: --hard-classes chooses windows: give --crop H W too", file=sys.stderr)
        return 2
    ds.class_weights = None if class_weights is None else np.asarray(class_weights)
    val = None
    if rank == 0 and (args.data / args.val_split).is_dir():
        val = DataLoader(
            SegmentationData(
                args.data,
                args.val_split,
                class_ids,
                cfg.input_scale,
                False,
                progress=not quiet,
                depth=cfg.depth,
            ),
            batch_size=8,
        )
    args.out.mkdir(parents=True, exist_ok=True)
    if rank == 0:
        (args.out / "run.json").write_text(json.dumps(run, indent=1))

    def save(name: str) -> None:
        checkpoint.save(
            args.out / name,
            {
                **run,
                "model": net.state_dict(),
                "optimizer": opt.state_dict(),
                "scheduler": sched.state_dict(),
                "step": step,
                "history": log.history,
                "best": log.best,
                "class_weights": None if ds.class_weights is None else ds.class_weights.tolist(),
            },
        )

    start, seen, done = time.perf_counter(), 0, step >= args.steps
    epoch = step // max(1, len(ds) // (args.batch * world))  # a resumed run goes on, not over
    net.train()
    while not done:
        ds.set_epoch(epoch)
        if world > 1:
            sampler = DistributedSampler(ds, seed=args.seed)
            sampler.set_epoch(epoch)
        else:
            sampler = RandomSampler(ds, generator=torch.Generator().manual_seed(args.seed + epoch))
        for x, y in DataLoader(ds, batch_size=args.batch, sampler=sampler, drop_last=True):
            x, y = x.to(device), y.to(device)
            with torch.autocast(device.type, dtype=torch.bfloat16, enabled=args.bf16):
                logits = model(x)
            loss = segmentation_loss(logits.float(), y)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            sched.step()
            step += 1
            seen += len(x) * world
            elapsed = time.perf_counter() - start
            budget_out = args.time_budget is not None and elapsed > args.time_budget
            done = step >= args.steps or distributed.any_rank(budget_out, device)
            if rank == 0 and step % args.log_every == 0:
                rate = seen / elapsed
                log.add(
                    {
                        "kind": "train",
                        "step": step,
                        "loss": float(loss.detach()),
                        "images_per_s": rate,
                    }
                )
                if not quiet:
                    eta = (args.steps - step) * args.batch * world / max(rate, 1e-9)
                    print(
                        f"step {step}/{args.steps} loss {float(loss.detach()):.4f} | "
                        f"{rate:.1f} images/s, ETA {eta / 60:.1f} min",
                        flush=True,
                    )
            if rank == 0 and (step % args.eval_every == 0 or done):
                score = None
                if val is not None:
                    v = validate(net, val, cfg.n_classes, device)
                    log.add({"kind": "val", "step": step, **v})
                    if not quiet:
                        print(
                            f"validation at step {step}: mean IoU {100 * v['miou']:.1f}%",
                            flush=True,
                        )
                    score = v["miou"]
                    if args.hard_classes:
                        iou = np.array([np.nan if x is None else x for x in v["per_class_iou"]])
                        ds.class_weights = hard_class_weights(iou)
                log.checkpoint(save, score)
                plot(log.history, args.out / "curves.png")
            if args.hard_classes and world > 1 and (step % args.eval_every == 0 or done):
                n = cfg.n_classes
                mine = ds.class_weights if ds.class_weights is not None else np.full(n, np.nan)
                theirs = distributed.from_rank0(mine, device)
                ds.class_weights = None if np.isnan(theirs).all() else theirs
            if done:
                break
        epoch += 1
    distributed.teardown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
