import importlib
import json
import shutil
from pathlib import Path

import pytest
import torch

from perception.nn import checkpoint
from perception.recipe import main
from perception.training.loop import TrainingError
from perception.training.precision import native_bf16
from perception.training.recipe import (
    BY_NAME,
    STAGES,
    Command,
    commands,
    missing_inputs,
    progress,
    run,
)


def test_the_recipe_feeds_each_stage_what_the_one_before_wrote():
    todo = commands(Path("d"), Path("r"), extra=("--threads", "1"), weights=Path("w"))
    assert all(c.weights == Path("w") for c in todo)  # the data and the ablation too
    n_data = len(BY_NAME["data"].steps)
    assert [c.stage for c in todo][: n_data + 1] == ["data"] * n_data + ["colour"]
    assert [s.name for s in STAGES] == list(dict.fromkeys(c.stage for c in todo))
    by_stage = {c.stage: c.shell() for c in todo}
    assert "--init-colour w/colour.pt" in by_stage["wposenet"]
    assert "--init-colour w/colour.pt" in by_stage["densefusion"]
    assert "--estimator w/densefusion.pt" in by_stage["densefusion_refiner"]
    assert "--init-colour w/colour.pt" in by_stage["ablation"]
    # the loop's options go to the training commands only
    assert all(c.argv[-2:] == ("--threads", "1") for c in todo if c.module == "perception.train")
    assert not any("--threads" in c.argv for c in todo if c.module != "perception.train")


def test_every_recipe_command_is_one_its_command_line_accepts():
    from perception.train import config

    mix = "train+views_rest+train_textures+train_pile+train_packed"
    for c in commands(Path("d"), Path("r")):
        args = importlib.import_module(c.module).parser().parse_args(list(c.argv))
        if c.module == "perception.train":
            cfg = config(args)
            assert cfg.loop.out.parent == Path("r")
            # the third round, and the refiners on its estimators, train on the mix
            third = "round3" in str(cfg.loop.out) or cfg.stage == "refiner"
            assert cfg.split == (mix if third else "train+views_rest")
            assert cfg.augmentation.appearance == (0.2 if third else 0.0)
            assert cfg.val_split == ("val+val_pile" if third else "val")


def test_the_two_networks_share_one_budget():
    todo = {c.stage: c.argv for c in commands(Path("d"), Path("r"))}
    budget = [todo[m][todo[m].index("--steps") + 1] for m in ("wposenet", "densefusion")]
    assert budget[0] == budget[1]


def test_a_long_stage_runs_in_parts_each_from_the_last_ones_weights():
    todo = [c for c in commands(Path("d"), Path("r"), weights=Path("w")) if c.stage == "wposenet"]
    assert [c.stop_at for c in todo] == list(range(3000, 42001, 3000))

    def option(c, name):
        return c.argv[c.argv.index(name) + 1]

    # the first round on one schedule to 12000, the second on one to 30000 in a folder of its
    # own, so that its first part starts a new optimiser from the first round's weights; the
    # third likewise to 42000
    steps = ["12000"] * 4 + ["30000"] * 6 + ["42000"] * 4
    assert [option(c, "--steps") for c in todo] == steps
    outs = ["r/wposenet"] * 4 + ["r/wposenet_round2"] * 6 + ["r/wposenet_round3"] * 4
    assert [option(c, "--out") for c in todo] == outs
    assert all(c.out == Path(option(c, "--out")) for c in todo)
    assert "--continue-from" not in todo[0].argv
    assert all(option(c, "--continue-from") == "w/wposenet.pt" for c in todo[1:])


def test_a_refiner_waits_for_its_estimators_last_round(tmp_path):
    checkpoint.save(tmp_path / "wposenet.pt", {"architecture": "wposenet", "step": 12000})
    assert missing_inputs("wposenet_refiner", tmp_path) == [tmp_path / "wposenet.pt"]
    checkpoint.save(tmp_path / "wposenet.pt", {"architecture": "wposenet", "step": 30000})
    assert missing_inputs("wposenet_refiner", tmp_path) == [tmp_path / "wposenet.pt"]
    checkpoint.save(tmp_path / "wposenet.pt", {"architecture": "wposenet", "step": 42000})
    assert missing_inputs("wposenet_refiner", tmp_path) == []


def test_a_stage_before_its_inputs_exist_names_the_stage_to_run_first(tmp_path, capsys):
    assert missing_inputs("wposenet", tmp_path) == [tmp_path / "colour.pt"]
    argv = ["--data", str(tmp_path), "--runs", str(tmp_path), "--weights", str(tmp_path)]
    assert main([*argv, "--only", "wposenet"]) == 2
    err = capsys.readouterr().err
    assert "colour.pt" in err and "run that stage first" in err
    assert not (tmp_path / "wposenet").exists()


def test_a_stage_in_parts_keeps_each_parts_weights_and_goes_on_from_them_elsewhere(
    tiny_bop, tmp_path
):
    weights, runs = tmp_path / "kept", tmp_path / "runs"
    base = ("--data", str(tiny_bop), "--out", str(runs / "colour"), "--val-split", "")
    base += ("--model", "colour_coordinates", "--steps", "8", "--batch", "4", "--crop", "32")
    base += ("--width", "0.25", "--eval-every", "4", "--warmup", "2", "--log-every", "1", "--quiet")
    first = Command("colour", "perception.train", (*base, "--stop-at", "4"), 4, weights)
    init = ("--continue-from", str(weights / "colour.pt"))
    second = Command("colour", "perception.train", (*base, "--stop-at", "8", *init), 8, weights)
    run(first, log=lambda line: None)
    kept = checkpoint.load(weights / "colour.pt", "colour_coordinates")
    assert kept["step"] == 4
    floats = [v for v in kept["model"].values() if v.is_floating_point()]
    assert floats and all(v.dtype == torch.float16 for v in floats)
    shutil.rmtree(runs)  # another machine: nothing but the checkout
    run(second, log=lambda line: None)
    assert progress("colour", weights) == 8
    last = checkpoint.load(runs / "colour" / "last.pt")
    assert (last["step"], last["since"]) == (8, 4)
    log = [json.loads(line) for line in (runs / "colour" / "log.jsonl").read_text().splitlines()]
    lrs = [e["lr"] for e in log if e["kind"] == "train"]
    assert lrs and lrs[0] < 1e-3  # a new optimiser warms up, late on the one schedule
    parts = [json.loads(line) for line in (weights / "parts.jsonl").read_text().splitlines()]
    assert [(p["from_step"], p["to_step"]) for p in parts] == [(0, 4), (4, 8)]
    assert all(p["seconds"] > 0 for p in parts)
    assert all(p["precision"] == "fp32" for p in parts)  # the commands asked for no --bf16
    messages = []
    run(second, log=messages.append)  # done already: skipped, nothing written
    assert "skipped" in messages[0] and len(parts) == 2
    assert len((weights / "parts.jsonl").read_text().splitlines()) == 2


def test_an_unknown_stage_is_refused():
    with pytest.raises(TrainingError, match="unknown stages \\['colours'\\]"):
        commands(Path("d"), Path("r"), only=["colours"])


def test_print_writes_the_script_and_passes_options_after_the_separator(tmp_path, capsys):
    argv = ["--data", "d", "--runs", "r", "--only", "colour", "--print", "--", "--bf16"]
    assert main(argv) == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 2  # the colour stage's two parts
    assert all(x.startswith("python -m perception.train --data d") for x in lines)
    assert all(x.endswith("--bf16") for x in lines)


def test_bf16_only_where_the_cpu_computes_it_natively(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert not native_bf16({"avx2", "fma", "avx512f"})
    assert native_bf16({"avx2", "avx512_bf16"}) and native_bf16({"amx_bf16"})


@pytest.mark.parametrize("native", [False, True])
def test_the_recipe_chooses_the_precision_by_itself_unless_told(monkeypatch, native):
    monkeypatch.setattr("perception.training.recipe.native_bf16", lambda: native)

    def bf16(precision):
        todo = commands(Path("d"), Path("r"), only=["wposenet"], precision=precision)
        return {"--bf16" in c.argv for c in todo}

    assert bf16("auto") == {native}
    assert bf16("bf16") == {True} and bf16("fp32") == {False}
    with pytest.raises(TrainingError, match="choose one of auto, bf16, fp32"):
        bf16("fp16")
