"""Training the segmentation network on a rendered BOP split: its loss, validation by mean IoU,
and object-centred windows weighted by validation error, run by the shared loop."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.data import DataLoader

from perception.data.bop import object_entries
from perception.nn import registry
from perception.nn.segnet import SegNet, SegNetConfig
from perception.segmentation.data import SegmentationData, hard_class_weights
from perception.training import distributed
from perception.training.curves import plot_run
from perception.training.loop import LoopConfig, TrainingError, TrainingTask
from perception.training.loop import train as run_loop


@dataclass(frozen=True)
class SegTrainConfig:
    """One segmentation training run (`loop` holds the schedule, batch and budget)."""

    data: Path
    loop: LoopConfig
    split: str = "train"
    val_split: str = "val"
    rgb_only: bool = False  # colour alone, without the depth channel
    crop: tuple[int, int] | None = None  # object-centred windows (H, W) at the network's scale
    hard_classes: bool = False  # with crop: windows centred more often on low-IoU objects
    # start from this segmentation checkpoint's weights (its objects must be the data's)
    init: Path | None = None

    def __post_init__(self) -> None:
        if self.hard_classes and not self.crop:
            raise TrainingError("hard classes choose windows: give a crop (--crop H W) too")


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


class SegmentationTask(TrainingTask):
    """The segmentation network, for `perception.training.loop.train`."""

    unit = "images"
    world = 1  # processes, as `setup` finds them

    def __init__(self, cfg: SegTrainConfig):
        self.cfg = cfg
        self.objects = object_entries(cfg.data)
        self.class_ids = [o["id"] for o in self.objects]
        self.net_cfg = SegNetConfig(n_classes=len(self.class_ids) + 1, depth=not cfg.rgb_only)
        self.class_weights: np.ndarray | None = None
        self.val = None

    def run_config(self) -> dict:
        c, loop = self.cfg, self.cfg.loop
        return {
            "architecture": SegNet.architecture,
            "config": asdict(self.net_cfg),
            "objects": self.objects,
            "train": {
                "data": str(c.data),
                "split": c.split,
                "steps": loop.steps,
                "batch": loop.batch,
                "processes": self.world,
                "lr": loop.lr,
                "seed": loop.seed,
                "bf16": loop.bf16,
                "crop": list(c.crop) if c.crop else None,
                "hard_classes": c.hard_classes,
                "init": str(c.init) if c.init else None,
            },
        }

    def setup(self, device: torch.device, rank: int, world: int) -> None:
        self.rank, self.world = rank, world

    def same_run(self, state: dict, run: dict) -> bool:
        return (SegNetConfig.from_dict(state["config"]), state["objects"]) == (
            self.net_cfg,
            self.objects,
        )

    def network(self, device: torch.device) -> torch.nn.Module:
        net = SegNet(self.net_cfg).to(device)
        if self.cfg.init is not None:
            start, ckpt = registry.load(self.cfg.init, SegNet.architecture, device)
            if [o["id"] for o in ckpt["objects"]] != self.class_ids:
                raise TrainingError(
                    f"{self.cfg.init} segments objects {[o['id'] for o in ckpt['objects']]}, "
                    f"the data set {self.class_ids}: start from a checkpoint of the same objects"
                )
            if (start.cfg.depth, start.cfg.widths) != (self.net_cfg.depth, self.net_cfg.widths):
                raise TrainingError(
                    f"{self.cfg.init} is another network (depth {start.cfg.depth}, widths "
                    f"{start.cfg.widths}): start from one of this run's shape"
                )
            # Its weights, not its label convention: this run's labels are centred.
            net.load_state_dict(start.state_dict())
        return net

    def optimizer(self, net: torch.nn.Module, lr: float) -> torch.optim.Optimizer:
        return torch.optim.AdamW(net.parameters(), lr=lr, weight_decay=1e-4)

    def train_data(self, rank: int) -> SegmentationData:
        c, quiet = self.cfg, self.cfg.loop.quiet or rank != 0
        ds = SegmentationData(
            c.data,
            c.split,
            self.class_ids,
            self.net_cfg.input_scale,
            True,
            c.loop.seed,
            progress=not quiet,
            depth=self.net_cfg.depth,
            crop=tuple(c.crop) if c.crop else None,
        )
        ds.class_weights = self.class_weights
        self.ds = ds
        if rank == 0 and all((c.data / v).is_dir() for v in c.val_split.split("+") if v):
            val = SegmentationData(
                c.data,
                c.val_split,
                self.class_ids,
                self.net_cfg.input_scale,
                False,
                progress=not quiet,
                depth=self.net_cfg.depth,
            )
            self.val = DataLoader(val, batch_size=8)
        return ds

    def loss(self, model, batch) -> tuple[torch.Tensor, dict[str, float]]:
        x, y = batch
        return segmentation_loss(model(x).float(), y), {}

    def validate(self, net, device) -> tuple[dict, float] | None:
        if self.val is None:
            return None
        v = validate(net, self.val, self.net_cfg.n_classes, device)
        return v, v["miou"]

    def describe(self, step: int, v: dict) -> str:
        return f"validation at step {step}: mean IoU {100 * v['miou']:.1f}%"

    def after_validation(self, v: dict | None, device: torch.device, world: int) -> None:
        """With hard classes, rank 0's new window weights go to every rank."""
        if not self.cfg.hard_classes:
            return
        if v is not None:
            iou = np.array([np.nan if x is None else x for x in v["per_class_iou"]])
            self.ds.class_weights = hard_class_weights(iou)
        if world > 1:
            n = self.net_cfg.n_classes
            mine = self.ds.class_weights
            theirs = distributed.from_rank0(
                mine if mine is not None else np.full(n, np.nan), device
            )
            self.ds.class_weights = None if np.isnan(theirs).all() else theirs

    def extra_state(self) -> dict:
        w = self.ds.class_weights
        return {"class_weights": None if w is None else w.tolist()}

    def load_extra_state(self, state: dict) -> None:
        w = state.get("class_weights")
        self.class_weights = None if w is None else np.asarray(w)

    def plot(self, history: list[dict], path: Path) -> None:
        plot_run(
            history,
            path,
            [("miou", "o-", "mean IoU")],
            loss_label="weighted cross-entropy + Dice",
            scale=100.0,
            score_label="mean IoU (%)",
        )


def train(cfg: SegTrainConfig) -> dict:
    """Train (or resume) one segmentation run; returns the step reached, best mIoU, history."""
    return run_loop(SegmentationTask(cfg), cfg.loop)
