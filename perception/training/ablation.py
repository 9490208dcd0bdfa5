"""The paper's ablation (Table III): three pair encodings, each without and with DCM, trained on
one equal budget, the same data, objects and seed (the command is `python -m perception.ablation`).

Each variant is an ordinary pose training run in OUT/<encoding>[_dcm]; running the ablation again
resumes every unfinished run from its last checkpoint.
"""

from __future__ import annotations

import multiprocessing as mp
import os
from dataclasses import dataclass, field, fields
from pathlib import Path

from perception.training.loop_config import LoopConfig
from perception.training.pose_config import PoseTrainConfig

ENCODINGS = ("els", "con", "lrbp")
# Six objects of different shapes, sizes and textures; the report names them.
DEFAULT_OBJECTS = (2, 3, 5, 14, 15, 17)


@dataclass(frozen=True)
class AblationConfig:
    data: Path
    out: Path
    steps: int = 1500  # optimisation steps per variant
    batch: int = 16
    objects: tuple[int, ...] = DEFAULT_OBJECTS
    parallel: int = 1  # runs at once, each on its share of the cores
    seed: int = 0
    bf16: bool = False
    # The recipe every variant shares: PoseTrainConfig fields (split, rotation, allocentric,
    # crop, dcm_first, ...), so that the ablation reruns with what the experiments chose.
    recipe: dict = field(default_factory=dict)


def variant_dir(out: Path, encoding: str, dcm: bool) -> Path:
    return out / f"{encoding}{'_dcm' if dcm else ''}"


def variants(cfg: AblationConfig) -> list[PoseTrainConfig]:
    """The six runs, without DCM first."""
    threads = max(1, (os.cpu_count() or 1) // max(1, cfg.parallel))
    known = {f.name for f in fields(PoseTrainConfig)} - {"data", "loop", "pair_encoding", "dcm"}
    unknown = set(cfg.recipe) - known
    if unknown:
        raise ValueError(f"the ablation's recipe sets unknown options {sorted(unknown)}")
    runs = []
    for dcm in (False, True):
        for enc in ENCODINGS:
            loop = LoopConfig(
                out=variant_dir(cfg.out, enc, dcm),
                steps=cfg.steps,
                batch=cfg.batch,
                lr=1e-3,
                seed=cfg.seed,
                eval_every=max(1, cfg.steps // 3),
                bf16=cfg.bf16,
                threads=threads,
            )
            runs.append(
                PoseTrainConfig(
                    data=cfg.data,
                    loop=loop,
                    pair_encoding=enc,
                    dcm=dcm,
                    # Without a DCM head there is nothing to train first.
                    **{"objects": cfg.objects, **cfg.recipe, **({} if dcm else {"dcm_first": 0})},
                )
            )
    return runs


def _train(run: PoseTrainConfig) -> str | None:
    """Train one variant; the error's message if it failed (so one failure stops no other)."""
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    from perception.training.pose_training import train

    try:
        train(run)
    except (ValueError, FileNotFoundError) as exc:
        return str(exc)
    return None


def run_ablation(cfg: AblationConfig) -> dict[Path, str | None]:
    """Train (or resume) the six variants; run folder -> None when done, else the error."""
    from perception.data.crops import CropConfig
    from perception.data.pose_dataset import PoseDataset, SampleConfig

    runs = variants(cfg)
    crop = CropConfig(crop=runs[0].crop)
    splits = [*runs[0].split.split("+"), runs[0].val_split]
    for split in splits:  # decode the crops once, before the runs start side by side
        if split and (cfg.data / split).is_dir():
            PoseDataset(cfg.data, split, list(cfg.objects), SampleConfig(crop))
    if cfg.parallel <= 1:
        errors = [_train(r) for r in runs]
    else:
        with mp.get_context("spawn").Pool(cfg.parallel, maxtasksperchild=1) as pool:
            errors = pool.map(_train, runs, chunksize=1)
    return {r.loop.out: e for r, e in zip(runs, errors, strict=True)}
