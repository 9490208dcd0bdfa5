import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from perception.data.bop import object_entries
from perception.data.pose_dataset import EVALUATION, PoseDataset
from perception.nn import checkpoint, registry
from perception.train import config, parser
from perception.training.loop import TrainingError
from perception.training.pose_training import pose_loss, run_config, train


def train_args(argv):
    return train(config(parser().parse_args(argv)))


ARGS = [
    "--steps",
    "40",
    "--batch",
    "8",
    "--eval-every",
    "40",
    "--log-every",
    "10",
    "--width",
    "0.25",
    "--quiet",
]


def _fixed_batch(root):
    ds = PoseDataset(root, "train", list(range(1, 22)), EVALUATION, progress=False)
    return torch.utils.data.default_collate([ds[i] for i in range(min(16, len(ds)))])


def _loss_of(ckpt_or_run, batch):
    net = registry.build(ckpt_or_run["architecture"], ckpt_or_run["config"])
    if "model" in ckpt_or_run:
        net.load_state_dict(ckpt_or_run["model"])
    net.eval()
    with torch.no_grad():
        loss, _ = pose_loss(ckpt_or_run["architecture"], net, batch, ckpt_or_run["train"])
    return float(loss)


@pytest.mark.slow
def test_a_short_training_lowers_the_loss_and_writes_its_run(tiny_bop, tmp_path):
    out = tmp_path / "run"
    cfg = config(parser().parse_args(["--data", str(tiny_bop), "--out", str(out), *ARGS]))
    train(cfg)
    ckpt = checkpoint.load(out / "last.pt", "wposenet")
    run = json.loads((out / "run.json").read_text())
    torch.manual_seed(0)  # the same initial weights as the run started from
    before = _loss_of(run, _fixed_batch(tiny_bop))
    after = _loss_of(ckpt, _fixed_batch(tiny_bop))
    assert after < 0.8 * before
    assert ckpt["step"] == 40
    assert (out / "best.pt").exists() and (out / "curves.png").exists()
    kinds = [json.loads(line)["kind"] for line in (out / "log.jsonl").read_text().splitlines()]
    assert kinds.count("train") == 4 and kinds.count("val") == 1


@pytest.mark.slow
def test_rerunning_resumes_and_another_configuration_is_refused(tiny_bop, tmp_path):
    out = tmp_path / "run"
    base = ["--data", str(tiny_bop), "--out", str(out), *ARGS]
    train(config(parser().parse_args([*base[:-1], "--steps", "10", "--quiet"])))
    assert checkpoint.load(out / "last.pt")["step"] == 10
    train(config(parser().parse_args([*base, "--steps", "20"])))  # the same run, extended
    assert checkpoint.load(out / "last.pt")["step"] == 20
    with pytest.raises(TrainingError, match="another configuration"):
        train(config(parser().parse_args([*base, "--no-dcm"])))


def test_the_schedule_is_one_cosine_and_a_new_optimiser_warms_up_on_it():
    from perception.training.loop import cosine_factor

    assert cosine_factor(0, 100) == 1.0 and cosine_factor(100, 100) == pytest.approx(0.0)
    assert cosine_factor(50, 100) == pytest.approx(0.5)
    assert cosine_factor(150, 100) == pytest.approx(0.0)  # held after the last step
    # started part-way, at step 50: the cosine's value there, reached over 10 steps
    assert cosine_factor(50, 100, since=50, warmup=10) == pytest.approx(0.05)
    assert cosine_factor(59, 100, since=50, warmup=10) == pytest.approx(cosine_factor(59, 100))


def test_init_from_another_run_or_ahead_of_the_run_folder_is_refused(tiny_bop, tmp_path):
    out = tmp_path / "run"
    base = ["--data", str(tiny_bop), "--out", str(out), *ARGS]
    train(config(parser().parse_args([*base, "--steps", "4", "--stop-at", "2"])))
    assert checkpoint.load(out / "last.pt")["step"] == 2  # a part's end
    checkpoint.export(out / "last.pt", tmp_path / "part.pt", half=True)
    with pytest.raises(TrainingError, match="another configuration"):
        train(
            config(
                parser().parse_args(
                    [
                        *base,
                        "--no-dcm",
                        "--out",
                        str(tmp_path / "b"),
                        "--continue-from",
                        str(tmp_path / "part.pt"),
                    ]
                )
            )
        )
    ahead = tmp_path / "ahead.pt"
    checkpoint.save(ahead, {**checkpoint.load(tmp_path / "part.pt"), "step": 3})
    with pytest.raises(TrainingError, match="behind --continue-from"):
        train(config(parser().parse_args([*base, "--steps", "4", "--continue-from", str(ahead)])))


@pytest.mark.slow
def test_refiner_stage_trains_on_a_frozen_estimator(tiny_bop, tmp_path):
    est = tmp_path / "est"
    train_args(["--data", str(tiny_bop), "--out", str(est), *ARGS[:1], "5", *ARGS[2:]])
    ref = tmp_path / "ref"
    train_args(
        [
            "--data",
            str(tiny_bop),
            "--out",
            str(ref),
            "--stage",
            "refiner",
            "--estimator",
            str(est / "best.pt"),
            *ARGS[:1],
            "5",
            *ARGS[2:],
        ]
    )
    assert checkpoint.load(ref / "last.pt", "refiner")["step"] == 5


WRITER = """
import sys, torch
from perception.nn import checkpoint
i = 0
while True:
    i += 1
    checkpoint.save(sys.argv[1], {"step": i, "model": {"w": torch.full((2_000_000,), float(i))}})
"""


@pytest.mark.slow
def test_a_killed_run_resumes_from_last_pt_written_between_evaluations(tiny_bop, tmp_path):
    out = tmp_path / "run"
    base = ["--data", str(tiny_bop), "--out", str(out), *ARGS, "--save-every", "3"]
    cmd = [sys.executable, "-m", "perception.train", *base, "--steps", "1000", "--eval-every"]
    proc = subprocess.Popen([*cmd, "1000", "--threads", "1"], env={**os.environ})
    try:
        deadline = time.time() + 120
        while not (out / "last.pt").exists():
            assert proc.poll() is None and time.time() < deadline
            time.sleep(0.1)
    finally:
        proc.send_signal(signal.SIGKILL)  # a stop with no warning, long before any evaluation
        proc.wait()
    step = checkpoint.load(out / "last.pt")["step"]
    assert 3 <= step < 1000 and step % 3 == 0
    assert train_args([*base, "--steps", str(step + 2), "--eval-every", "1000"])["step"] == step + 2


@pytest.mark.slow
def test_a_checkpoint_killed_mid_write_is_never_half_written(tmp_path):
    path = tmp_path / "last.pt"
    checkpoint.save(path, {"step": 0, "model": {"w": torch.zeros(2_000_000)}})
    for delay in (0.0, 0.013, 0.031):
        proc = subprocess.Popen(
            [sys.executable, "-c", WRITER, str(path)], env={**os.environ, "PYTHONPATH": os.getcwd()}
        )
        deadline = time.time() + 60
        while checkpoint.load(path)["step"] < 2 and time.time() < deadline:
            time.sleep(0.01)  # wait until the writer is saving in a loop
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        ckpt = checkpoint.load(path)
        assert ckpt["step"] >= 2
        w = ckpt["model"]["w"]
        assert torch.all(w == float(ckpt["step"]))  # a whole, consistent checkpoint


def test_checkpoints_are_data_not_code(tmp_path):
    path = tmp_path / "evil.pt"
    torch.save({"format": checkpoint.FORMAT, "payload": object()}, path)  # needs unpickling code
    with pytest.raises(checkpoint.CheckpointError, match="not a checkpoint this project") as e:
        checkpoint.load(path)
    assert "weights_only" not in str(e.value)  # torch's advice to run its code is not passed on
    readme = Path(__file__).resolve().parents[1] / "README.md"
    with pytest.raises(checkpoint.CheckpointError, match="not a checkpoint this project"):
        checkpoint.load(readme)
    with pytest.raises(checkpoint.CheckpointError, match="does not exist"):
        checkpoint.load(tmp_path / "missing.pt")


@pytest.mark.slow
def test_dcm_first_trains_the_dcm_head_alone_then_both(tiny_bop):
    batch = _fixed_batch(tiny_bop)
    cfg = config(parser().parse_args(["--data", str(tiny_bop), "--out", "x", "--dcm-first", "3"]))
    run = run_config(cfg, object_entries(tiny_bop))
    net = registry.build(run["architecture"], run["config"]).eval()
    with torch.no_grad():
        early, parts = pose_loss("wposenet", net, batch, run["train"], step=2)
        late, _ = pose_loss("wposenet", net, batch, run["train"], step=3)
    assert float(early) == pytest.approx(parts["dcm"], rel=1e-5)
    assert float(late) == pytest.approx(parts["dcm"] + parts["pr"], rel=1e-5)
    with pytest.raises(TrainingError, match="DCM head"):
        config(parser().parse_args(["--data", ".", "--out", "x", "--dcm-first", "3", "--no-dcm"]))


@pytest.mark.slow
def test_an_experiment_trains_its_run_and_is_reported(tiny_bop, tmp_path):
    from perception.training.experiments import BY_NAME, ExperimentConfig, report, run

    cfg = ExperimentConfig(tiny_bop, tmp_path / "runs", steps=4, batch=4, objects=(2, 3, 5))
    assert cfg.train_config(BY_NAME["6d"]).rotation == "6d"
    run(cfg, ["6d"])
    rows = report(cfg, tmp_path / "report")
    assert list(rows) == ["6d"] and rows["6d"]["samples"] == 16
    assert 0 <= rows["6d"]["best"]["add_s_auc"] <= 100
    table = (tmp_path / "report" / "experiments.md").read_text()
    assert "| 6d | the continuous 6D rotation" in table
    assert (tmp_path / "report" / "experiments.png").stat().st_size > 1000


def _write_run_log(folder, auc: float) -> None:
    folder.mkdir(parents=True)
    entries = [
        {"kind": "train", "step": 10, "samples_per_s": 8.0},
        {"kind": "val", "step": 10, "add_s_auc": auc, "rotation_median": 90.0},
    ]
    (folder / "log.jsonl").write_text("".join(json.dumps(e) + "\n" for e in entries))


def test_a_report_keeps_the_rows_of_runs_it_can_no_longer_find(tmp_path):
    from perception.training.experiments import ExperimentConfig, report

    cfg = ExperimentConfig(tmp_path, tmp_path / "runs", steps=10, batch=4, objects=(2, 15))
    _write_run_log(cfg.runs / "baseline", 40.0)
    _write_run_log(cfg.runs / "6d", 30.0)
    report(cfg, tmp_path / "report")
    # a new machine: the runs are gone, one experiment is rerun and a new one added
    shutil.rmtree(cfg.runs)
    _write_run_log(cfg.runs / "6d", 35.0)
    _write_run_log(cfg.runs / "allocentric", 50.0)
    rows = report(cfg, tmp_path / "report")
    assert {k: r["last"]["add_s_auc"] for k, r in rows.items()} == {
        "baseline": 40.0,
        "6d": 35.0,
        "allocentric": 50.0,
    }
    table = (tmp_path / "report" / "experiments.md").read_text()
    assert "| baseline (earlier) |" in table and "| 6d |" in table
    other = ExperimentConfig(tmp_path, cfg.runs, steps=10, batch=4, objects=(2, 3))
    with pytest.raises(TrainingError, match="another folder"):
        report(other, tmp_path / "report")
    assert json.loads((tmp_path / "report" / "experiments.json").read_text())["objects"] == [2, 15]


def test_the_ablation_shares_a_recipe_across_its_variants(tmp_path):
    from perception.training.ablation import AblationConfig, variants

    recipe = {"rotation": "6d", "dcm_first": 10, "split": "train+views"}
    runs = variants(AblationConfig(tmp_path, tmp_path / "runs", recipe=recipe))
    assert len(runs) == 6 and {r.rotation for r in runs} == {"6d"}
    assert {r.split for r in runs} == {"train+views"}
    assert sorted((r.dcm, r.dcm_first) for r in runs) == [(False, 0)] * 3 + [(True, 10)] * 3
    with pytest.raises(ValueError, match="unknown options"):
        variants(AblationConfig(tmp_path, tmp_path / "runs", recipe={"rotaton": "6d"}))


@pytest.mark.slow
def test_the_colour_encoder_starts_either_estimator_and_must_know_its_objects(tiny_bop, tmp_path):
    from perception.training.pose_training import PoseTask

    colour = tmp_path / "colour"
    short = ["--steps", "2", "--batch", "4", "--eval-every", "2", "--width", "0.25", "--quiet"]
    base = ["--data", str(tiny_bop), "--objects", "2", "3", *short]
    train_args([*base, "--out", str(colour), "--model", "colour_coordinates"])
    pretrained = checkpoint.load(colour / "last.pt", "colour_coordinates")["model"]
    for model in ("wposenet", "densefusion"):
        argv = [*base, "--out", str(tmp_path / model), "--model", model]
        net = PoseTask(
            config(parser().parse_args([*argv, "--init-colour", str(colour / "last.pt")]))
        )
        state = net.network(torch.device("cpu")).state_dict()
        for name, value in pretrained.items():
            if name.startswith("cnn."):
                assert torch.equal(state[f"encoder.{name}"], value), (model, name)
    more = [
        "--data",
        str(tiny_bop),
        "--objects",
        "2",
        "3",
        "5",
        *short,
        "--out",
        str(tmp_path / "x"),
    ]
    task = PoseTask(config(parser().parse_args([*more, "--init-colour", str(colour / "last.pt")])))
    with pytest.raises(TrainingError, match="not trained on 006_mustard_bottle"):
        task.network(torch.device("cpu"))
    with pytest.raises(TrainingError, match="not of the colour network itself"):
        config(parser().parse_args([*more, "--model", "colour_coordinates", "--init-colour", "c"]))


def test_the_ablation_command_passes_the_colour_encoder_to_every_variant(tmp_path):
    from perception.ablation import config as ablation_config
    from perception.ablation import parser as ablation_parser
    from perception.training.ablation import variants

    argv = ["--data", str(tmp_path), "--out", str(tmp_path / "runs"), "--init-colour", "c.pt"]
    runs = variants(ablation_config(ablation_parser().parse_args(argv)))
    assert {str(r.init_colour) for r in runs} == {"c.pt"} and len(runs) == 6
