import importlib
from pathlib import Path

import pytest

from perception.recipe import main
from perception.training.loop import TrainingError
from perception.training.recipe import STAGES, commands, missing_inputs


def test_the_recipe_feeds_each_stage_what_the_one_before_wrote():
    todo = commands(Path("d"), Path("r"), extra=("--threads", "1"))
    assert [c.stage for c in todo][:5] == ["data"] * 4 + ["colour"]
    assert [s.name for s in STAGES] == list(dict.fromkeys(c.stage for c in todo))
    by_stage = {c.stage: c.shell() for c in todo}
    assert "--init-colour r/colour/best.pt" in by_stage["wposenet"]
    assert "--init-colour r/colour/best.pt" in by_stage["densefusion"]
    assert "--estimator r/densefusion/best.pt" in by_stage["densefusion_refiner"]
    assert "--init-colour r/colour/best.pt" in by_stage["ablation"]
    # the loop's options go to the training commands only
    assert all(c.argv[-2:] == ("--threads", "1") for c in todo if c.module == "perception.train")
    assert not any("--threads" in c.argv for c in todo if c.module != "perception.train")


def test_every_recipe_command_is_one_its_command_line_accepts():
    from perception.train import config

    for c in commands(Path("d"), Path("r")):
        args = importlib.import_module(c.module).parser().parse_args(list(c.argv))
        if c.module == "perception.train":
            cfg = config(args)
            assert cfg.split == "train+views_rest" and cfg.loop.out.parent == Path("r")


def test_the_two_networks_share_one_budget():
    todo = {c.stage: c.argv for c in commands(Path("d"), Path("r"))}
    budget = [todo[m][todo[m].index("--steps") + 1] for m in ("wposenet", "densefusion")]
    assert budget[0] == budget[1]


def test_a_stage_before_its_inputs_exist_names_the_stage_to_run_first(tmp_path, capsys):
    assert missing_inputs("wposenet", tmp_path) == [tmp_path / "colour/best.pt"]
    assert main(["--data", str(tmp_path), "--runs", str(tmp_path), "--only", "wposenet"]) == 2
    err = capsys.readouterr().err
    assert "colour/best.pt" in err and "run that stage first" in err
    assert not (tmp_path / "wposenet").exists()


def test_an_unknown_stage_is_refused():
    with pytest.raises(TrainingError, match="unknown stages \\['colours'\\]"):
        commands(Path("d"), Path("r"), only=["colours"])


def test_print_writes_the_script_and_passes_options_after_the_separator(tmp_path, capsys):
    argv = ["--data", "d", "--runs", "r", "--only", "colour", "--print", "--", "--bf16"]
    assert main(argv) == 0
    (line,) = capsys.readouterr().out.splitlines()
    assert line.startswith("python -m perception.train --data d") and line.endswith("--bf16")
