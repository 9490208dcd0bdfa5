"""How validation accuracy grows with the samples a run has seen: the curve on a log scale, a
straight-line trend in log(samples) fitted to its later points, and the samples that trend
would need to reach a target (the paper's 87 ADD(S) AUC).

A log-linear trend is the simplest honest extrapolation of a learning curve that has not yet
bent over; a curve that saturates reaches the target later than it says, or never, so the
estimate is a lower bound on the cost.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

PAPER_ADDS_AUC = 87.1  # W-PoseNet on YCB-Video (the paper's Table I)


@dataclass(frozen=True)
class Trend:
    slope: float  # AUC points per tenfold samples
    intercept: float  # AUC at 1 sample (log10(samples) = 0)
    fitted_from: int  # samples of the first point of the fit

    def at(self, samples: np.ndarray | float) -> np.ndarray | float:
        return self.intercept + self.slope * np.log10(samples)

    def samples_for(self, auc: float) -> float:
        """Samples at which the trend reaches `auc`; inf when it does not rise."""
        if self.slope <= 0:
            return float("inf")
        return float(10 ** ((auc - self.intercept) / self.slope))


def _record(run: Path) -> tuple[int, list[dict]]:
    """(batch of one process, logged entries) of RUN: a run folder (its run.json and
    log.jsonl) or a checkpoint (exported weights keep their validation history)."""
    run = Path(run)
    if run.is_file():
        import torch

        ckpt = torch.load(run, map_location="cpu", weights_only=True)
        return int(ckpt["train"]["batch"]), ckpt.get("history", [])
    batch = json.loads((run / "run.json").read_text())["train"]["batch"]
    lines = (run / "log.jsonl").read_text().splitlines()
    return int(batch), [json.loads(x) for x in lines if x.strip()]


def batch_of(run: Path) -> int:
    """The batch of one process of RUN (a run folder or a checkpoint)."""
    return _record(run)[0]


def curve(run: Path) -> tuple[np.ndarray, np.ndarray]:
    """(samples seen, validation ADD(S) AUC) at each validation of RUN: a run folder (its
    log.jsonl and run.json) or a checkpoint (exported weights keep their validation history).
    Samples are steps times the batch of one process."""
    batch, val = _record(run)
    val = [e for e in val if e.get("kind", "val") == "val" and e["step"] > 0 and "add_s_auc" in e]
    steps = {}
    for e in val:  # a resumed run may log one step twice; the later entry wins
        steps[e["step"]] = e["add_s_auc"]
    s = np.array(sorted(steps), dtype=float)
    return s * batch, np.array([steps[k] for k in sorted(steps)])


def revalidated_curve(
    checkpoints: list[Path], data: Path, split: str, max_samples: int = 400
) -> tuple[np.ndarray, np.ndarray]:
    """(samples seen, ADD(S) AUC) of checkpoints of one run, each validated again on `split` of
    `data` as training validates (its first `max_samples` instances, the checkpoint's own crop,
    points and seed, no augmentation): a run whose rounds validated on different frames put
    back on one set. W-PoseNet and the DenseFusion-style network only (the refiner needs its
    estimator)."""
    import torch
    from torch.utils.data import DataLoader

    from perception.data.crops import CropConfig
    from perception.data.pose_dataset import EVALUATION, PoseDataset, SampleConfig
    from perception.nn import registry
    from perception.training.pose_training import validate

    points, sets = [], {}
    for path in checkpoints:
        net, ckpt = registry.load(path, ("wposenet", "densefusion"))
        cfg = ckpt["train"]
        sample = SampleConfig(
            CropConfig(crop=cfg["crop"]),
            cfg["points"],
            cfg["model_points"],
            EVALUATION.augmentation,
            cfg["seed"],
        )
        ids = tuple(o["id"] for o in ckpt["objects"])
        if (ids, sample) not in sets:  # one run's checkpoints share their frames: read once
            sets[ids, sample] = PoseDataset(Path(data), split, list(ids), sample)
        loader = DataLoader(sets[ids, sample], batch_size=int(cfg["batch"]), shuffle=False)
        with torch.no_grad():
            v = validate(ckpt["architecture"], net, loader, "cpu", cfg, None, max_samples)
        points.append((int(ckpt["step"]) * int(cfg["batch"]), v["add_s_auc"]))
    points.sort()
    return np.array([p[0] for p in points], float), np.array([p[1] for p in points])


def fit(samples: np.ndarray, auc: np.ndarray, later_share: float = 0.5) -> Trend:
    """Least squares of AUC on log10(samples) over the later `later_share` of the points (the
    early ones climb from the untrained start); at least two points."""
    if len(samples) < 2:
        raise ValueError("a trend needs at least two validations")
    first = min(len(samples) - 2, int(len(samples) * (1 - later_share)))
    x, y = np.log10(samples[first:]), auc[first:]
    slope, intercept = np.polyfit(x, y, 1)
    return Trend(float(slope), float(intercept), int(samples[first]))


def fit_at(samples: np.ndarray, auc: np.ndarray, steps: list[int], batch: int) -> Trend:
    """Least squares of AUC on log10(samples) over the validations at `steps` only: for a run
    in rounds, the ends of its schedules, where each round's rate has decayed."""
    wanted = np.array(steps, dtype=float) * batch
    keep = np.isin(samples, wanted)
    missing = sorted(set(steps) - {int(x) // batch for x in samples[keep]})
    if missing:
        raise ValueError(f"the run has no validation at steps {missing}")
    if keep.sum() < 2:
        raise ValueError("a trend needs at least two validations: pass two --ends or more")
    slope, intercept = np.polyfit(np.log10(samples[keep]), auc[keep], 1)
    return Trend(float(slope), float(intercept), int(samples[keep][0]))


def plot(
    runs: dict[str, tuple[np.ndarray, np.ndarray]], trend: Trend | None, target: float, path: Path
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from perception.training.curves import save_figure

    fig, ax = plt.subplots(figsize=(7, 4.5))
    for name, (s, a) in runs.items():
        ax.plot(s, a, "o-", label=name)
    if trend is not None:
        hi = min(trend.samples_for(target), 1e12)
        xs = np.logspace(np.log10(trend.fitted_from), np.log10(max(hi, trend.fitted_from * 10)))
        ax.plot(xs, trend.at(xs), "k--", lw=1, label=f"trend: {trend.slope:.1f} per x10 samples")
    ax.axhline(target, color="grey", lw=1, ls=":", label=f"paper: {target}")
    ax.set(xscale="log", xlabel="training samples seen", ylabel="validation ADD(S) AUC")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    save_figure(fig, path)
