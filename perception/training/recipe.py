"""The final training recipe as data: the data set, then every network's run, in order, each
an ordinary command that resumes where it stopped (the command is `python -m perception.recipe`).

The recipe was chosen on the validation split by the experiments in docs/orientation.md: the
colour encoder trained alone on per-pixel model coordinates first, then W-PoseNet and the
DenseFusion-style baseline from it on the same budget, each one's refiner, and the paper's
ablation from the same encoder. A long training stage runs in parts; each part's weights are
kept in the checkout (`PROGRESS`), and the next part starts from them.
"""

from __future__ import annotations

import importlib
import json
import time
from dataclasses import dataclass
from pathlib import Path

from perception.errors import TrainingError
from perception.training.precision import native_bf16, precision_of
from scenes.machine import cpu_name

# Frames for training and for choosing checkpoints, test frames only for the report, and cheap
# views of objects resting as frames' do (docs/perception.md, "Data sets"). The third round's
# frames follow: objects wearing random appearances, piled and packed clutter (half of them
# wearing random appearances too), and clutter for validation and the report.
DATA = (
    ("perception.generate", "--out {data} --split train --seed 100 --frames 1500"),
    ("perception.generate", "--out {data} --split val --seed 200 --frames 200"),
    ("perception.generate", "--out {data} --split test --seed 300 --frames 200"),
    ("perception.generate_views", "--out {data} --split views_rest --views 2000 --seed 600"),
    (
        "perception.generate",
        "--out {data} --split train_textures --seed 110 --frames 1500 --random-textures 0.7",
    ),
    (
        "perception.generate",
        "--out {data} --split train_pile --seed 120 --frames 500 --placement pile "
        "--random-textures 0.5",
    ),
    (
        "perception.generate",
        "--out {data} --split train_packed --seed 130 --frames 250 --placement packed "
        "--random-textures 0.5",
    ),
    (
        "perception.generate",
        "--out {data} --split val_pile --seed 210 --frames 40 --placement pile",
    ),
    (
        "perception.generate",
        "--out {data} --split test_pile --seed 700 --frames 100 --placement pile",
    ),
)
# The rounds' data: the first two on the proxies' own textures, the third on the mix, its
# samples' colours remixed one time in five (`perception.train --appearance`).
_PROXIES = "--split train+views_rest"
_MIX = (
    "--split train+views_rest+train_textures+train_pile+train_packed --val-split val+val_pile "
    "--appearance 0.2"
)
ROUND_DATA = (_PROXIES, _PROXIES, f"{_MIX} --lr 2e-3")
_TRAIN = "--data {data} --crop 64 --seed 0"
# Where each training stage's progress is kept: its weights at the end of its latest part, in
# half precision, meant to be committed, so that a stopped run or a new machine loses at most
# the part under way (a run folder's last.pt outside the checkout is only a convenience).
PROGRESS = Path(__file__).resolve().parents[1] / "weights" / "recipe"


@dataclass(frozen=True)
class Stage:
    name: str
    # Its commands, each `python -m MODULE ARGS`, ARGS with {data}, {runs} and {weights} (the
    # progress folder) to fill in; a training stage's one `perception.train` command without
    # its run folder and schedule, which the recipe adds per part.
    steps: tuple[tuple[str, str], ...]
    needs: tuple[str, ...] = ()  # stages whose finished weights (WEIGHTS/STAGE.pt) it reads
    # A training stage: the last step of each of its rounds, one cosine schedule each, the
    # rounds after the first going on from the weights the one before ended with (a new
    # optimiser, warmed up), in a run folder of their own; each round runs in parts of `part`
    # steps, each a separate command that stops at its share of the round's schedule.
    rounds: tuple[int, ...] = ()
    part: int = 0
    # Each round's own options (its data, say), appended to `steps`' command; () for none.
    round_args: tuple[str, ...] = ()

    @property
    def total(self) -> int:
        """The step the stage ends at (0: not a training stage)."""
        return self.rounds[-1] if self.rounds else 0

    @property
    def parts(self) -> int:
        return self.total // self.part if self.part else 1

    def round_of(self, step: int) -> int:
        """The round (0 the first) that the part ending at `step` belongs to."""
        return next(r for r, end in enumerate(self.rounds) if step <= end)

    def run_folder(self, runs: Path, step: int) -> Path:
        """Its run folder: one per round, and one per input whose training went on for rounds
        (a refiner for an estimator's last round does not resume one for its first)."""
        r = self.round_of(step)
        name = self.name if r == 0 else f"{self.name}_round{r + 1}"
        for need in self.needs:
            if len(BY_NAME[need].rounds) > 1:
                name += f"_on{BY_NAME[need].total}"
        return runs / name


def _training(
    name: str, options: str, rounds: tuple[int, ...], part: int, needs=(), round_args=None
) -> Stage:
    return Stage(
        name,
        (("perception.train", f"{_TRAIN} {options}"),),
        needs=tuple(needs),
        rounds=rounds,
        part=part,
        round_args=tuple(round_args or (_PROXIES,) * len(rounds)),
    )


# Parts of at most about 40 minutes of one core on the 2-vCPU Xeon (docs/benchmarks.md): far
# under the three hours that a part may take at most. Each network's second round (steps
# 12000-30000, a warm restart at 0.65 of the peak rate) was added once the first had ended on
# a validation curve still rising by 12 points per tenfold samples (docs/orientation.md). The
# third (30000-42000) adds random appearances and clutter (issue 46): W-PoseNet trained on
# the proxies' textures alone failed on photographic ones; its peak rate 2e-3 restarts it at
# 0.19 of that (3.8e-4), about where the second round had decayed to at its midpoint.
STAGES = (
    Stage("data", DATA),
    _training("colour", "--model colour_coordinates --eval-every 500", (6000,), 3000),
    *(
        _training(
            model,
            f"--model {model} --init-colour {{weights}}/colour.pt --eval-every 1000",
            rounds=(12000, 30000, 42000),
            part=3000,
            needs=("colour",),
            round_args=ROUND_DATA,
        )
        for model in ("wposenet", "densefusion")
    ),
    *(
        _training(
            f"{model}_refiner",
            f"--stage refiner --estimator {{weights}}/{model}.pt --eval-every 500",
            rounds=(3000,),
            part=3000,
            needs=(model,),
            round_args=(_MIX,),
        )
        for model in ("wposenet", "densefusion")
    ),
    Stage(
        "ablation",
        (
            (
                "perception.ablation",
                "--data {data} --out {runs}/ablation --split train+views_rest "
                "--crop 64 --init-colour {weights}/colour.pt",
            ),
        ),
        needs=("colour",),
    ),
)
BY_NAME = {s.name: s for s in STAGES}


PRECISIONS = ("auto", "bf16", "fp32")


@dataclass(frozen=True)
class Command:
    stage: str
    module: str
    argv: tuple[str, ...]
    stop_at: int | None = None  # a training part's last step
    weights: Path = PROGRESS  # where the training stages' progress is kept

    @property
    def out(self) -> Path | None:
        """A training part's run folder (its `--out`)."""
        return Path(self.argv[self.argv.index("--out") + 1]) if "--out" in self.argv else None

    def shell(self) -> str:
        return " ".join(("python", "-m", self.module, *self.argv))


def commands(
    data: Path,
    runs: Path,
    only: list[str] | None = None,
    extra: tuple[str, ...] = (),
    weights: Path = PROGRESS,
    precision: str = "auto",
) -> list[Command]:
    """The recipe's commands, in order; `extra` (the training loop's options: --threads,
    --bf16, --time-budget, ...) goes to every `perception.train` command. A training stage's
    part after the first goes on from the one before's weights (`--continue-from`) where its run
    folder is gone. `precision` 'auto' trains in bf16 where the hardware computes it natively
    (`perception.training.precision`), 'bf16' or 'fp32' forces one."""
    if precision not in PRECISIONS:
        raise TrainingError(f"precision {precision!r}: choose one of {', '.join(PRECISIONS)}")
    unknown = sorted(set(only or ()) - set(BY_NAME))
    if unknown:
        raise TrainingError(f"unknown stages {unknown}; the recipe has {', '.join(BY_NAME)}")
    bf16 = precision == "bf16" or (precision == "auto" and native_bf16())
    autocast = ("--bf16",) if bf16 and "--bf16" not in extra else ()
    out = []
    for stage in STAGES:
        if only and stage.name not in only:
            continue
        for module, args in stage.steps:
            argv = tuple(args.format(data=data, runs=runs, weights=weights).split())
            if module != "perception.train":
                out.append(Command(stage.name, module, argv, weights=weights))
                continue
            for k in range(1, stage.parts + 1):
                stop = stage.part * k
                out_dir = stage.run_folder(runs, stop)
                r = stage.round_of(stop)
                round_data = tuple(stage.round_args[r].split())
                schedule = ("--out", str(out_dir), "--steps", str(stage.rounds[r]))
                schedule += ("--stop-at", str(stop))
                init = ("--continue-from", str(weights / f"{stage.name}.pt")) if k > 1 else ()
                full = argv + round_data + schedule + init + autocast + extra
                out.append(Command(stage.name, module, full, stop, weights))
    return out


def progress(stage: str, weights: Path = PROGRESS) -> int:
    """The step a training stage's kept weights reached (0: none yet, or made from inputs other
    than the finished weights of the stages it needs, say a refiner for an estimator's earlier
    round)."""
    from perception.nn import checkpoint

    path = weights / f"{stage}.pt"
    if not path.exists():
        return 0
    made_from = kept_inputs(stage, weights)
    if made_from is not None and made_from != finished_inputs(stage):
        return 0
    return int(checkpoint.load(path).get("step", 0))


def finished_inputs(stage: str) -> dict[str, int]:
    """The step each stage that `stage` needs ends at."""
    return {need: BY_NAME[need].total for need in BY_NAME[stage].needs}


def kept_inputs(stage: str, weights: Path = PROGRESS) -> dict[str, int] | None:
    """The steps of the inputs that the stage's latest kept part was trained from, as its line
    in parts.jsonl records them (None: no line, or one that does not say)."""
    path = weights / "parts.jsonl"
    lines = path.read_text().splitlines() if path.exists() else []
    entries = [json.loads(line) for line in lines if line.strip()]
    mine = [e for e in entries if e.get("stage") == stage]
    return mine[-1].get("inputs") if mine else None


def missing_inputs(stage: str, weights: Path = PROGRESS) -> list[Path]:
    """The finished weights of earlier stages that `stage` reads and that are not there yet."""
    return [
        weights / f"{need}.pt"
        for need in BY_NAME[stage].needs
        if progress(need, weights) < BY_NAME[need].total
    ]


def run(command: Command, log=print) -> None:
    """Run one command in this process, after checking that what it needs exists; a training
    part already in the kept weights is skipped, and one that ends is exported there."""
    weights = command.weights
    missing = missing_inputs(command.stage, weights)
    if missing:
        raise TrainingError(
            f"stage {command.stage} needs {', '.join(map(str, missing))}, the finished "
            "weights of an earlier stage: run that stage first (`--only` names stages; see "
            "`--print`)"
        )
    if command.stop_at is not None and progress(command.stage, weights) >= command.stop_at:
        log(f"[recipe] {command.stage} is past step {command.stop_at} in {weights}: skipped")
        return
    start = time.monotonic()
    main = importlib.import_module(command.module).main
    rc = main(list(command.argv))
    if rc:
        raise TrainingError(f"`{command.shell()}` failed (exit status {rc})")
    if command.stop_at is not None:
        _keep(command, command.out / "last.pt", weights, time.monotonic() - start, log)


def _keep(command: Command, last: Path, weights: Path, seconds: float, log) -> None:
    """Export the part's weights (half precision) into the progress folder, and log its cost."""
    import torch

    from perception.nn import checkpoint

    before = progress(command.stage, weights)
    target = weights / f"{command.stage}.pt"
    written = checkpoint.export(last, target, half=True)
    entry = {
        "stage": command.stage,
        "from_step": before,
        "to_step": written.get("step"),
        "inputs": {need: progress(need, weights) for need in BY_NAME[command.stage].needs},
        "seconds": round(seconds, 1),
        "threads": torch.get_num_threads(),
        "precision": precision_of(command.argv),
        "cpu": cpu_name(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%S"),
    }
    with open(weights / "parts.jsonl", "a") as f:
        f.write(json.dumps(entry) + "\n")
    log(
        f"[recipe] {command.stage} at step {entry['to_step']}: weights kept in {target} "
        f"({target.stat().st_size / 1e6:.1f} MB); commit it with {weights / 'parts.jsonl'}"
    )
