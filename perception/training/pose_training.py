"""Training W-PoseNet, the DenseFusion-style baseline, or the refiner on a frozen estimator: the
pose trainer's loss and validation, run by the shared loop (`perception.training.loop`)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch
from torch.utils.data import DataLoader, Dataset, Subset

from perception.data.bop import object_entries
from perception.data.crops import CropConfig
from perception.data.pose_dataset import (
    EVALUATION,
    Augmentation,
    JoinedDataset,
    PoseDataset,
    SampleConfig,
)
from perception.geometry import metrics
from perception.nn import checkpoint, predict, registry
from perception.nn.encoder import EncoderConfig
from perception.nn.rotation import quaternion_to_matrix
from perception.training import losses
from perception.training.curves import plot_run
from perception.training.loop import TrainingError, TrainingTask
from perception.training.loop import train as run_loop
from perception.training.pose_config import PoseTrainConfig


def _spread(ds: JoinedDataset, n: int) -> Dataset:
    """n samples evenly spaced over the joined splits, so that validation (which scores its
    first `val_samples`) sees every split in proportion, not only the first."""
    if len(ds) <= n:
        return ds
    return Subset(ds, np.linspace(0, len(ds) - 1, n).round().astype(int).tolist())


def network_config(cfg: PoseTrainConfig, n_objects: int):
    enc = EncoderConfig(width=cfg.width, crop=cfg.crop, n_points=cfg.points)
    cls = registry.ARCHITECTURES[cfg.architecture][1]
    if cfg.architecture == "refiner":
        return cls(n_objects=n_objects, d_rgb=enc.d_rgb)
    if cfg.architecture == "colour_coordinates":
        return cls(n_objects=n_objects, encoder=enc)
    if cfg.architecture == "wposenet":
        return cls(
            n_objects=n_objects,
            encoder=enc,
            pair_encoding=cfg.pair_encoding,
            dcm=cfg.dcm,
            rotation=cfg.rotation,
            allocentric=cfg.allocentric,
        )
    return cls(n_objects=n_objects, encoder=enc)


def run_config(cfg: PoseTrainConfig, objects: list[dict]) -> dict:
    loop = cfg.loop
    return {
        "architecture": cfg.architecture,
        "config": registry.config_to_dict(network_config(cfg, len(objects))),
        "train": {
            "lambda_dcm": cfg.lambda_dcm,
            "dcm_first": cfg.dcm_first,
            "lr": loop.lr,
            "batch": loop.batch,
            "steps": loop.steps,
            "seed": loop.seed,
            "crop": cfg.crop,
            "points": cfg.points,
            "model_points": cfg.model_points,
            "refine_iterations": cfg.refine_iterations,
            "bf16": loop.bf16,
            "appearance": cfg.augmentation.appearance,
            "colourless": cfg.augmentation.colourless,
            "data": str(cfg.data),
            "split": cfg.split,
            "estimator": str(cfg.estimator) if cfg.estimator else None,
            "init_colour": str(cfg.init_colour) if cfg.init_colour else None,
        },
        "objects": objects,
    }


def optimizer(net: torch.nn.Module, lr: float) -> torch.optim.Optimizer:
    """Adam, fused: one kernel for every parameter, a third of the for-loop Adam's time on a CPU."""
    return torch.optim.Adam(net.parameters(), lr=lr, fused=True)


def pose_loss(
    arch: str, net, batch: dict, train_cfg: dict, estimator=None, step: int | None = None
) -> tuple[torch.Tensor, dict]:
    """The training loss of one batch and its parts: L_PR (+ lambda L_DCM) for W-PoseNet (L_DCM
    alone for its first `dcm_first` steps), DenseFusion's confidence-weighted loss, or the
    refiner's loss summed over its iterations."""
    sym = batch["symmetric"]
    if arch == "wposenet":
        R, trans, canon, _ = net(batch["rgb"], batch["points"], batch["choose"], batch["obj"])
        pr = losses.point_matching(R, trans.float(), batch["model_points"], batch["target"], sym)
        pose_weight = 0.0 if step is not None and step < train_cfg.get("dcm_first", 0) else 1.0
        loss, parts = pose_weight * pr.mean(), {"pr": float(pr.mean().detach())}
        if canon is not None:
            d = losses.dcm(canon.float(), batch["canonical"])
            loss = loss + train_cfg["lambda_dcm"] * d.mean()
            parts["dcm"] = float(d.mean().detach())
        return loss, parts
    if arch == "colour_coordinates":
        d = losses.dcm(
            net(batch["rgb"], batch["points"], batch["choose"], batch["obj"]).float(),
            batch["canonical"],
        )
        return d.mean(), {"dcm": float(d.mean().detach())}
    if arch == "densefusion":
        quat, trans, conf, _ = net(batch["rgb"], batch["points"], batch["choose"], batch["obj"])
        R = quaternion_to_matrix(quat.float())
        loss, dists = losses.densefusion_confidence(
            R, trans.float(), conf.float(), batch["model_points"], batch["target"], sym
        )
        return loss.mean(), {"dis": float(dists.mean().detach())}
    return _refiner_loss(net, batch, train_cfg, estimator)


def _refiner_loss(net, batch: dict, train_cfg: dict, estimator) -> tuple[torch.Tensor, dict]:
    with torch.no_grad():
        R, t, _, emb = predict.estimate(estimator, batch)
    total, parts = 0.0, {}
    for k in range(train_cfg["refine_iterations"]):
        # Each iteration learns to correct the pose it is given (DenseFusion's scheme).
        ((R, t),) = net(
            batch["points"], emb.float().detach(), batch["obj"], R.detach(), t.detach(), 1
        )
        pm = losses.point_matching(R, t, batch["model_points"], batch["target"], batch["symmetric"])
        total = total + pm.mean()
        parts[f"it{k + 1}"] = float(pm.mean().detach())
    return total, parts


@torch.no_grad()
def validate(
    arch: str, net, loader, device, train_cfg: dict, estimator=None, max_samples: int = 400
) -> dict:
    """On up to max_samples validation instances: ADD(S) AUC, the share under 2 cm, the median
    rotation error of the non-symmetric objects, and for W-PoseNet's DCM head its per-pixel
    error against the best constant (each object's mean model coordinate), both in metres."""
    was_training = net.training
    net.eval()
    errors, rot, dcm_err, dcm_obj, canon_gt = [], [], [], [], []
    for batch in loader:
        batch = {k: v.to(device) for k, v in batch.items()}
        canon = None
        if arch == "colour_coordinates":
            canon = net(batch["rgb"], batch["points"], batch["choose"], batch["obj"])
            dcm_err.extend(losses.dcm(canon.float(), batch["canonical"]).cpu().numpy().tolist())
            dcm_obj.extend(batch["obj_id"].cpu().numpy().tolist())
            canon_gt.extend(batch["canonical"].cpu().numpy())
            if len(dcm_err) >= max_samples:
                break
            continue
        if arch == "refiner":
            R, t, _, emb = predict.estimate(estimator, batch)
            R, t = predict.refine(net, batch, emb, R, t, train_cfg["refine_iterations"])
        elif arch == "wposenet":
            R, t, canon, _ = net(batch["rgb"], batch["points"], batch["choose"], batch["obj"])
            R, t = R.float(), t.float()
        else:
            R, t, _, _ = predict.estimate(net, batch)
        e = losses.point_matching(R, t, batch["model_points"], batch["target"], batch["symmetric"])
        errors.extend(e.cpu().numpy().tolist())
        cos = ((R @ batch["R"].transpose(1, 2)).diagonal(dim1=1, dim2=2).sum(-1) - 1) / 2
        angle = torch.rad2deg(torch.arccos(cos.clamp(-1, 1)))
        rot.extend(angle[~batch["symmetric"]].cpu().numpy().tolist())
        if canon is not None:
            dcm_err.extend(losses.dcm(canon.float(), batch["canonical"]).cpu().numpy().tolist())
            dcm_obj.extend(batch["obj_id"].cpu().numpy().tolist())
            canon_gt.extend(batch["canonical"].cpu().numpy())
        if len(errors) >= max_samples:
            break
    net.train(was_training)
    errors = np.asarray(errors)
    out = (
        {
            "add_s_auc": 100 * metrics.auc(errors),
            "under_2cm": 100 * metrics.share_below(errors, 0.02),
            "rotation_median": float(np.median(rot)) if rot else float("nan"),
            "n": len(errors),
        }
        if len(errors)
        else {"n": len(dcm_err)}
    )
    if dcm_err:
        out.update(dcm_against_constant(np.asarray(dcm_err), np.asarray(dcm_obj), canon_gt))
    return out


def dcm_against_constant(err: np.ndarray, obj: np.ndarray, gt: list[np.ndarray]) -> dict:
    """Mean per-pixel DCM error and what predicting each object's mean model coordinate for
    every pixel would score on the same instances (the level a head that learned nothing
    reaches), in metres."""
    const = np.zeros(len(err))
    ratio = {}
    for o in np.unique(obj):
        idx = np.nonzero(obj == o)[0]
        centre = np.concatenate([gt[i] for i in idx]).mean(axis=0)
        for i in idx:
            const[i] = np.linalg.norm(gt[i] - centre, axis=1).mean()
        ratio[str(int(o))] = float(err[idx].mean() / const[idx].mean())
    return {
        "dcm_error": float(err.mean()),
        "dcm_constant": float(const.mean()),
        "dcm_ratio_by_object": ratio,
    }


def plot_curves(history: list[dict], path: Path) -> None:
    val = [h for h in history if h["kind"] == "val"]
    if val and "add_s_auc" not in val[-1]:  # colour_coordinates: coordinates, no pose
        scores = [("dcm_error", "o-", "DCM error (cm)"), ("dcm_constant", "s-", "constant (cm)")]
        plot_run(history, path, scores, "training loss", scale=100.0, score_label="cm")
        return
    plot_run(
        history,
        path,
        [("add_s_auc", "o-", "ADD(S) AUC"), ("under_2cm", "s-", "< 2 cm")],
        loss_label="training loss",
        scale=1.0,
    )


class PoseTask(TrainingTask):
    """W-PoseNet, DenseFusion or the refiner, for `perception.training.loop.train`."""

    def __init__(self, cfg: PoseTrainConfig):
        self.cfg = cfg
        self.objects = object_entries(cfg.data, list(cfg.objects) or None)
        self.run = run_config(cfg, self.objects)
        self.estimator = None
        self.device = torch.device("cpu")

    def setup(self, device: torch.device, rank: int, world: int) -> None:
        self.device, self.rank = device, rank
        if self.cfg.architecture == "refiner":
            est, ckpt = registry.load(self.cfg.estimator, registry.ESTIMATORS, device)
            if ckpt["objects"] != self.objects:
                raise TrainingError("the estimator was trained on another object set")
            self.estimator = est.requires_grad_(False)

    def run_config(self) -> dict:
        return self.run

    def network(self, device: torch.device) -> torch.nn.Module:
        net = registry.build(self.run["architecture"], self.run["config"]).to(device)
        if self.cfg.init_colour is not None:
            from perception.nn.colour_coordinates import colour_encoder_state

            ckpt = checkpoint.load(self.cfg.init_colour, "colour_coordinates", device)
            # Only the encoder is taken, and it serves any object it was trained on.
            missing = [o["name"] for o in self.objects if o not in ckpt["objects"]]
            if missing:
                raise TrainingError(
                    f"{self.cfg.init_colour} was not trained on {', '.join(missing)}: train"
                    " the colour network on a set that holds every object of this run"
                )
            width = ckpt["config"]["encoder"]["width"]
            if width != self.cfg.width:
                raise TrainingError(
                    f"{self.cfg.init_colour} has a colour encoder of width {width}, this run"
                    f" {self.cfg.width}: pass --width {width}"
                )
            loaded = net.load_state_dict(colour_encoder_state(ckpt), strict=False)
            assert not loaded.unexpected_keys, loaded.unexpected_keys
        return net.to(memory_format=torch.channels_last) if device.type == "cpu" else net

    def optimizer(self, net: torch.nn.Module, lr: float) -> torch.optim.Optimizer:
        return optimizer(net, lr)

    def _data(self, split: str, augmentation: Augmentation, progress: bool) -> PoseDataset:
        c = self.cfg
        sample = SampleConfig(
            CropConfig(crop=c.crop), c.points, c.model_points, augmentation, c.loop.seed
        )
        ids = [o["id"] for o in self.objects]
        return PoseDataset(c.data, split, ids, sample, cache_root=c.cache, progress=progress)

    def train_data(self, rank: int) -> PoseDataset | JoinedDataset:
        progress = rank == 0 and not self.cfg.loop.quiet
        parts = [self._data(s, self.cfg.augmentation, progress) for s in self.cfg.split.split("+")]
        ds = parts[0] if len(parts) == 1 else JoinedDataset(parts)
        self.val_loader = None
        # Several validation splits (`val+val_pile`) are scored as one.
        vals = [v for v in (self.cfg.val_split or "").split("+") if v]
        if vals and all((self.cfg.data / v).is_dir() for v in vals) and rank == 0:
            val_parts = [
                self._data(v, EVALUATION.augmentation, not self.cfg.loop.quiet) for v in vals
            ]
            val_ds = (
                val_parts[0]
                if len(val_parts) == 1
                else _spread(JoinedDataset(val_parts), self.cfg.val_samples)
            )
            self.val_loader = DataLoader(val_ds, batch_size=self.cfg.loop.batch, shuffle=False)
        return ds

    def begin_step(self, step: int) -> None:
        self.step = step

    def loss(self, model, batch) -> tuple[torch.Tensor, dict[str, float]]:
        arch, train_cfg = self.run["architecture"], self.run["train"]
        return pose_loss(arch, model, batch, train_cfg, self.estimator, getattr(self, "step", None))

    def validate(self, net, device) -> tuple[dict, float] | None:
        if self.val_loader is None:
            return None
        v = validate(
            self.run["architecture"],
            net,
            self.val_loader,
            device,
            self.run["train"],
            self.estimator,
            self.cfg.val_samples,
        )
        # A network without a pose is chosen by its coordinates' error.
        return v, v["add_s_auc"] if "add_s_auc" in v else -v["dcm_error"]

    def describe(self, step: int, v: dict) -> str:
        dcm = (
            f", DCM {100 * v['dcm_error']:.1f} cm (constant {100 * v['dcm_constant']:.1f})"
            if "dcm_error" in v
            else ""
        )
        if "add_s_auc" not in v:
            return f"validation at step {step}: {dcm[2:]} ({v['n']} instances)"
        return (
            f"validation at step {step}: ADD(S) AUC {v['add_s_auc']:.1f}, "
            f"< 2 cm {v['under_2cm']:.1f}%, rotation {v['rotation_median']:.0f} deg "
            f"(median, non-symmetric){dcm} ({v['n']} instances)"
        )

    def plot(self, history: list[dict], path: Path) -> None:
        plot_curves(history, path)


def train(cfg: PoseTrainConfig) -> dict:
    """Train (or resume) one pose run; returns the step reached, best score and history."""
    return run_loop(PoseTask(cfg), cfg.loop)
