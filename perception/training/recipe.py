"""The final training recipe as data: the data set, then every network's run, in order, each
an ordinary command that resumes where it stopped (the command is `python -m perception.recipe`).

The recipe was chosen on the validation split by the experiments in docs/orientation.md: the
colour encoder trained alone on per-pixel model coordinates first, then W-PoseNet and the
DenseFusion-style baseline from it on the same budget, each one's refiner, and the paper's
ablation from the same encoder.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from pathlib import Path

from perception.training.loop import TrainingError

# Frames for training and for choosing checkpoints, test frames only for the report, and cheap
# views of objects resting as frames' do (docs/perception.md, "Data sets").
DATA = (
    ("perception.generate", "--out {data} --split train --seed 100 --frames 1500"),
    ("perception.generate", "--out {data} --split val --seed 200 --frames 200"),
    ("perception.generate", "--out {data} --split test --seed 300 --frames 200"),
    ("perception.generate_views", "--out {data} --split views_rest --views 2000 --seed 600"),
)
_TRAIN = "--data {data} --split train+views_rest --crop 64 --seed 0"


@dataclass(frozen=True)
class Stage:
    name: str
    # Its commands, each `python -m MODULE ARGS`, ARGS with {data} and {runs} to fill in.
    steps: tuple[tuple[str, str], ...]
    needs: tuple[str, ...] = ()  # files under RUNS that earlier stages write


STAGES = (
    Stage("data", DATA),
    Stage(
        "colour",
        (
            (
                "perception.train",
                f"{_TRAIN} --out {{runs}}/colour --model colour_coordinates "
                "--steps 6000 --eval-every 500",
            ),
        ),
    ),
    *(
        Stage(
            model,
            (
                (
                    "perception.train",
                    f"{_TRAIN} --out {{runs}}/{model} --model {model} "
                    "--init-colour {runs}/colour/best.pt --steps 12000 --eval-every 1000",
                ),
            ),
            needs=("colour/best.pt",),
        )
        for model in ("wposenet", "densefusion")
    ),
    *(
        Stage(
            f"{model}_refiner",
            (
                (
                    "perception.train",
                    f"{_TRAIN} --out {{runs}}/{model}_refiner --stage refiner "
                    f"--estimator {{runs}}/{model}/best.pt --steps 3000 --eval-every 500",
                ),
            ),
            needs=(f"{model}/best.pt",),
        )
        for model in ("wposenet", "densefusion")
    ),
    Stage(
        "ablation",
        (
            (
                "perception.ablation",
                "--data {data} --out {runs}/ablation --split train+views_rest "
                "--crop 64 --init-colour {runs}/colour/best.pt",
            ),
        ),
        needs=("colour/best.pt",),
    ),
)
BY_NAME = {s.name: s for s in STAGES}


@dataclass(frozen=True)
class Command:
    stage: str
    module: str
    argv: tuple[str, ...]

    def shell(self) -> str:
        return " ".join(("python", "-m", self.module, *self.argv))


def commands(
    data: Path, runs: Path, only: list[str] | None = None, extra: tuple[str, ...] = ()
) -> list[Command]:
    """The recipe's commands, in order; `extra` (the training loop's options: --threads,
    --bf16, --time-budget, ...) goes to every `perception.train` command."""
    unknown = sorted(set(only or ()) - set(BY_NAME))
    if unknown:
        raise TrainingError(f"unknown stages {unknown}; the recipe has {', '.join(BY_NAME)}")
    out = []
    for stage in STAGES:
        if only and stage.name not in only:
            continue
        for module, args in stage.steps:
            argv = tuple(args.format(data=data, runs=runs).split())
            argv += extra if module == "perception.train" else ()
            out.append(Command(stage.name, module, argv))
    return out


def missing_inputs(stage: str, runs: Path) -> list[Path]:
    return [runs / need for need in BY_NAME[stage].needs if not (runs / need).exists()]


def run(command: Command, runs: Path) -> None:
    """Run one command in this process, after checking that what it needs exists."""
    missing = missing_inputs(command.stage, runs)
    if missing:
        raise TrainingError(
            f"stage {command.stage} needs {', '.join(map(str, missing))}, which an earlier "
            "stage writes: run that stage first (`--only` names stages; see `--print`)"
        )
    main = importlib.import_module(command.module).main
    rc = main(list(command.argv))
    if rc:
        raise TrainingError(f"`{command.shell()}` failed (exit status {rc})")
