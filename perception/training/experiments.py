"""Short training experiments on one fixed budget, to find what keeps W-PoseNet from learning
orientation (the command is `python -m perception.experiments`).

Each experiment is an ordinary pose training run in RUNS/<name>, that differs from the shipped
recipe (`baseline`) only by the options it names; its validation history is the result. The
report reads every run's log, so runs trained side by side (one process per core) or resumed
later land in one table.
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from perception.errors import TrainingError
from perception.training.ablation import DEFAULT_OBJECTS
from perception.training.loop_config import LoopConfig
from perception.training.pose_config import PoseTrainConfig


@dataclass(frozen=True)
class Experiment:
    name: str
    question: str
    options: dict = field(default_factory=dict)  # PoseTrainConfig fields that differ


EXPERIMENTS = (
    Experiment("baseline", "the shipped recipe: scene frames, quaternion, egocentric, lambda 1"),
    Experiment(
        "views",
        "cheap views (objects re-posed in one compiled world, uniformly random orientations) "
        "instead of scene frames",
        {"split": "views"},
    ),
    Experiment(
        "views_rest",
        "views whose objects rest in their stable poses (as frames' do) instead of random ones",
        {"split": "views_rest"},
    ),
    Experiment("crop96", "the shipped recipe's 96-pixel crop", {"crop": 96}),
    Experiment("views_crop96", "views with the 96-pixel crop", {"split": "views", "crop": 96}),
    Experiment("6d", "the continuous 6D rotation instead of quaternions", {"rotation": "6d"}),
    Experiment(
        "allocentric",
        "the rotation relative to the viewing ray",
        {"allocentric": True},
    ),
    Experiment(
        "views_6d_allo",
        "views, 6D and allocentric together",
        {"split": "views", "rotation": "6d", "allocentric": True},
    ),
    Experiment(
        "views_dcm10",
        "views with the DCM loss weighted 10x: the per-pixel coordinates as the main signal",
        {"split": "views", "lambda_dcm": 10.0},
    ),
    Experiment(
        "views_dcm_first",
        "views, the DCM head trained alone for the first 300 steps",
        {"split": "views", "dcm_first": 300},
    ),
    Experiment(
        "views_6d",
        "views with the 6D rotation",
        {"split": "views", "rotation": "6d"},
    ),
    Experiment(
        "colour_coordinates",
        "colour alone (W-PoseNet's PSPNet and a 1x1 head) regressing each pixel's model "
        "coordinates: can the colour encoder place pixels at all?",
        {"model": "colour_coordinates"},
    ),
    Experiment(
        "init_colour",
        "the colour encoder started from the colour_coordinates experiment's",
        {"init_colour": "{runs}/colour_coordinates/best.pt"},
    ),
    Experiment(
        "init_colour_6d",
        "the colour encoder started from colour_coordinates' and the 6D rotation",
        {"init_colour": "{runs}/colour_coordinates/best.pt", "rotation": "6d"},
    ),
    Experiment(
        "dcm_first",
        "the DCM head trained alone for the first 300 steps",
        {"dcm_first": 300},
    ),
    Experiment(
        "init_colour_allocentric",
        "the colour encoder started from colour_coordinates' and the rotation relative to the "
        "viewing ray",
        {"init_colour": "{runs}/colour_coordinates/best.pt", "allocentric": True},
    ),
    Experiment(
        "init_colour_dcm_first",
        "the colour encoder started from colour_coordinates' and the DCM head trained alone "
        "for the first 300 steps",
        {"init_colour": "{runs}/colour_coordinates/best.pt", "dcm_first": 300},
    ),
)
BY_NAME = {e.name: e for e in EXPERIMENTS}


@dataclass(frozen=True)
class ExperimentConfig:
    data: Path
    runs: Path
    steps: int = 2000
    batch: int = 16
    objects: tuple[int, ...] = DEFAULT_OBJECTS
    seed: int = 0
    bf16: bool = False
    threads: int | None = 1
    crop: int = 96  # every experiment's crop, unless it sets its own

    def train_config(self, e: Experiment) -> PoseTrainConfig:
        unknown = set(e.options) - {f.name for f in dataclasses.fields(PoseTrainConfig)}
        if unknown:
            raise ValueError(f"experiment {e.name} sets unknown options {sorted(unknown)}")
        options = {"crop": self.crop, **e.options}
        if "init_colour" in options:  # another experiment's weights, in this set of runs
            options["init_colour"] = Path(str(options["init_colour"]).format(runs=self.runs))
        loop = LoopConfig(
            out=self.runs / e.name,
            steps=self.steps,
            batch=self.batch,
            lr=1e-3,
            seed=self.seed,
            eval_every=max(1, self.steps // 8),
            bf16=self.bf16,
            threads=self.threads,
        )
        return PoseTrainConfig(data=self.data, loop=loop, objects=self.objects, **options)


def run(cfg: ExperimentConfig, names: list[str]) -> None:
    from perception.training.pose_training import train

    for name in names:
        train(cfg.train_config(BY_NAME[name]))


def summarise(folder: Path, batch: int) -> dict | None:
    """A run's validation history and its best and last validation, from RUN/log.jsonl."""
    log = folder / "log.jsonl"
    if not log.exists():
        return None
    entries = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    val = [e for e in entries if e["kind"] == "val"]
    train = [e for e in entries if e["kind"] == "train"]
    if not val:
        return None
    pose = "add_s_auc" in val[-1]
    best = (
        max(val, key=lambda e: e["add_s_auc"]) if pose else min(val, key=lambda e: e["dcm_error"])
    )
    rate = float(np.median([e["samples_per_s"] for e in train])) if train else None
    return {
        "steps": val[-1]["step"],
        "samples": val[-1]["step"] * batch,
        "samples_per_s": rate,
        "best": best,
        "last": val[-1],
        "history": [{k: e[k] for k in e if k != "kind"} for e in val],
    }


def _settings(cfg: ExperimentConfig) -> dict:
    return {"objects": list(cfg.objects), "batch": cfg.batch, "crop": cfg.crop, "seed": cfg.seed}


def earlier_rows(cfg: ExperimentConfig, path: Path) -> dict:
    """The rows of the report already at PATH, checked to share these runs' settings.

    Runs live outside the work tree and may be gone (another machine, a cleaned folder) while
    the report that measured them is kept: its rows stay in the report until rerun.
    """
    if not path.exists():
        return {}
    earlier = json.loads(path.read_text())
    mine = _settings(cfg)
    theirs = {k: earlier.get(k, v) for k, v in mine.items()}  # older reports lack crop, seed
    if theirs != mine:
        raise TrainingError(
            f"{path} reports experiments run with {theirs}, these runs have {mine}: write this "
            "report to another folder (--report) so that neither overwrites the other"
        )
    return earlier["runs"]


def report(cfg: ExperimentConfig, out: Path) -> dict:
    """Write OUT/experiments.md, .json and .png from every experiment run found, keeping the
    earlier report's rows for experiments whose runs are not in RUNS."""
    out.mkdir(parents=True, exist_ok=True)
    earlier = earlier_rows(cfg, out / "experiments.json")
    rows = {}
    for e in EXPERIMENTS:
        s = summarise(cfg.runs / e.name, cfg.batch)
        if s is not None:
            rows[e.name] = {"question": e.question, "options": e.options, **s}
        elif e.name in earlier:
            rows[e.name] = {**earlier[e.name], "earlier": True}
    rows |= {name: {**r, "earlier": True} for name, r in earlier.items() if name not in rows}
    from perception.data.bop import atomic_write_json

    atomic_write_json(out / "experiments.json", {**_settings(cfg), "runs": rows})
    (out / "experiments.md").write_text(_markdown(cfg, rows))
    _plot(rows, out / "experiments.png")
    return rows


def _fmt(v, spec: str) -> str:
    return "" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def _markdown(cfg: ExperimentConfig, rows: dict) -> str:
    lines = [
        "| experiment | what changes | samples | ADD(S) AUC (best) | ADD(S) AUC (last) | "
        "rotation error, median (last) | DCM error / constant (last) | DCM ratio by object "
        "(last) | samples/s |",
        "|---|---|---:|---:|---:|---:|---:|---|---:|",
    ]
    for name, r in rows.items():
        last, best = r["last"], r["best"]
        dcm = (
            f"{100 * last['dcm_error']:.1f} / {100 * last['dcm_constant']:.1f} cm"
            if "dcm_error" in last
            else ""
        )
        by_object = last.get("dcm_ratio_by_object", {})
        ratios = ", ".join(f"{k}: {by_object[k]:.2f}" for k in sorted(by_object, key=int))
        label = f"{name} (earlier)" if r.get("earlier") else name
        lines.append(
            f"| {label} | {r['question']} | {r['samples']:,} | {_fmt(best.get('add_s_auc'), '.1f')}"
            f" | {_fmt(last.get('add_s_auc'), '.1f')} | "
            f"{_fmt(last.get('rotation_median'), '.0f')} | {dcm} | {ratios} | "
            f"{_fmt(r['samples_per_s'], '.1f')} |"
        )
    return (
        f"Objects {list(cfg.objects)} (BOP ids), batch {cfg.batch}, crop {cfg.crop} unless the "
        "experiment sets its own, validation split `val` (oracle masks). Rotation error: median "
        "over the non-symmetric instances, degrees. DCM ratio: the head's per-pixel error over "
        "the best constant's (1: nothing learned). (earlier): kept from an earlier report, its "
        "run not in this report's runs folder.\n\n" + "\n".join(lines) + "\n"
    )


def _plot(rows: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from perception.training.curves import save_figure

    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    for name, r in rows.items():
        if "add_s_auc" not in r["last"]:
            continue  # no pose (colour_coordinates): its numbers are in the table
        samples = [h["step"] * r["samples"] / max(1, r["steps"]) for h in r["history"]]
        style, label = ("o--", f"{name} (earlier)") if r.get("earlier") else ("o-", name)
        ax[0].plot(samples, [h.get("add_s_auc", np.nan) for h in r["history"]], style, label=label)
        ax[1].plot(samples, [h.get("rotation_median", np.nan) for h in r["history"]], style)
    ax[0].set(xlabel="training samples seen", ylabel="validation ADD(S) AUC")
    ax[1].set(xlabel="training samples seen", ylabel="median rotation error (deg)")
    ax[0].legend(fontsize=8)
    for a in ax:
        a.grid(alpha=0.3)
    save_figure(fig, path)
