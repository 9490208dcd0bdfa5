"""Every long command survives the machine: killed with SIGKILL part-way, then run again with the
same arguments, it ends with the result an uninterrupted run gives (same seed, same files or
the same weights), and leaves no file half written."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest
import torch

from perception.nn import checkpoint

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
pytestmark = pytest.mark.slow


def command(module: str, *argv) -> list[str]:
    return [sys.executable, "-m", module, *map(str, argv)]


def kill_when(cmd: list[str], ready: Callable[[], bool], timeout: float = 300) -> None:
    """Start `cmd`, SIGKILL it once `ready()` holds; it must not have finished by then."""
    proc = subprocess.Popen(
        cmd, cwd=ROOT, env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE
    )
    deadline = time.time() + timeout
    try:
        while not ready():
            if proc.poll() is not None:
                pytest.fail(f"{cmd[2]} ended (status {proc.returncode}) before it could be killed")
            assert time.time() < deadline, f"{cmd[2]} never got far enough to be killed"
            time.sleep(0.02)
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()


def finish(cmd: list[str]) -> None:
    done = subprocess.run(cmd, cwd=ROOT, env=ENV, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]


def leftovers(folder: Path) -> list[Path]:
    """Files a write that was cut short leaves: temporary names, parts."""
    return [p for p in folder.rglob("*") if ".tmp" in p.name or ".part" in p.name]


def digests(folder: Path, skip: Callable[[Path], bool] = lambda p: False) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not skip(p)
    }


def count(folder: Path, pattern: str) -> int:
    return len(list(folder.glob(pattern))) if folder.exists() else 0


def same_weights(a: Path, b: Path) -> None:
    wa, wb = checkpoint.load(a)["model"], checkpoint.load(b)["model"]
    assert wa.keys() == wb.keys()
    for k in wa:
        torch.testing.assert_close(wa[k], wb[k], rtol=0, atol=0, msg=k)


def test_generate_killed_mid_run_resumes_to_the_same_frames(tmp_path):
    def cmd(out):
        return command(
            "perception.generate", "--out", out, "--split", "train", "--frames", 6,
            "--seed", 5, "--workers", 1,
        )  # fmt: skip

    killed, whole = tmp_path / "killed", tmp_path / "whole"
    kill_when(cmd(killed), lambda: count(killed / "train/000000/rgb", "*.png") >= 2)
    assert count(killed / "train/000000/rgb", "*.png") < 6
    finish(cmd(killed))
    finish(cmd(whole))
    assert not leftovers(killed)
    # the frames, their masks and ground truth, byte for byte (the summary's timings aside)
    frames = digests(killed / "train"), digests(whole / "train")
    assert frames[0] == frames[1] and len(frames[0]) > 6 * 3


def test_generate_views_killed_mid_run_resumes_to_the_same_views(tmp_path):
    def cmd(out):
        return command(
            "perception.generate_views", "--out", out, "--split", "views", "--views", 60,
            "--views-per-chunk", 20, "--seed", 3, "--workers", 1,
        )  # fmt: skip

    killed, whole = tmp_path / "killed", tmp_path / "whole"
    kill_when(cmd(killed), lambda: count(killed / "views", "*/meta.json") >= 1)
    finish(cmd(killed))
    finish(cmd(whole))
    assert not leftovers(killed)
    views = digests(killed / "views"), digests(whole / "views")
    assert views[0] == views[1] and views[0]


TRAIN = ("--steps", 24, "--batch", 4, "--eval-every", 12, "--log-every", 4, "--save-every", 5)
TRAIN += ("--width", 0.25, "--crop", 32, "--threads", 1, "--quiet")


def _saved_step(run: Path) -> int:
    try:
        return checkpoint.load(run / "last.pt")["step"]
    except checkpoint.CheckpointError:  # not there yet
        return 0


def test_train_killed_mid_run_resumes_to_the_same_weights(tiny_bop, tmp_path):
    def cmd(out):
        return command("perception.train", "--data", tiny_bop, "--out", out, *TRAIN)

    killed, whole = tmp_path / "killed", tmp_path / "whole"
    # killed after a save between evaluations, part-way through an epoch
    kill_when(cmd(killed), lambda: _saved_step(killed) >= 5)
    assert _saved_step(killed) < 24
    finish(cmd(killed))
    finish(cmd(whole))
    assert not leftovers(killed)
    assert checkpoint.load(killed / "last.pt")["step"] == 24
    same_weights(killed / "last.pt", whole / "last.pt")
    same_weights(killed / "best.pt", whole / "best.pt")


def test_segmentation_train_killed_mid_run_resumes_to_the_same_weights(tiny_bop, tmp_path):
    def cmd(out):
        return command(
            "perception.segmentation.train", "--data", tiny_bop, "--out", out, "--steps", 16,
            "--batch", 2, "--eval-every", 8, "--save-every", 3, "--log-every", 4,
            "--crop", 64, 64, "--threads", 1, "--quiet",
        )  # fmt: skip

    killed, whole = tmp_path / "killed", tmp_path / "whole"
    kill_when(cmd(killed), lambda: _saved_step(killed) >= 3)
    assert _saved_step(killed) < 16
    finish(cmd(killed))
    finish(cmd(whole))
    assert not leftovers(killed)
    same_weights(killed / "last.pt", whole / "last.pt")


RECIPE_PART = """
import sys
from pathlib import Path
from perception.training.recipe import Command, run
data, runs, weights = map(Path, sys.argv[1:4])
base = ("--data", str(data), "--out", str(runs / "colour"), "--val-split", "", "--model",
        "colour_coordinates", "--steps", "12", "--batch", "4", "--crop", "32", "--width", "0.25",
        "--eval-every", "6", "--save-every", "2", "--log-every", "2", "--warmup", "2",
        "--threads", "1", "--quiet")
for stop in (6, 12):
    init = ("--continue-from", str(weights / "colour.pt")) if stop > 6 else ()
    run(Command("colour", "perception.train", (*base, "--stop-at", str(stop), *init), stop,
                weights), log=lambda line: None)
"""


def test_a_recipe_stage_killed_mid_part_resumes_to_the_same_kept_weights(tiny_bop, tmp_path):
    """The recipe's machinery (`perception.training.recipe.run`: parts, kept weights,
    parts.jsonl) on a two-part stage of a tiny run; the recipe's own stages run for hours."""

    def cmd(root):
        return [
            sys.executable,
            "-c",
            RECIPE_PART,
            str(tiny_bop),
            str(root / "runs"),
            str(root / "w"),
        ]

    killed, whole = tmp_path / "killed", tmp_path / "whole"
    # killed in the second part, after the first part's weights were kept
    kill_when(cmd(killed), lambda: _saved_step(killed / "runs/colour") >= 8)
    parts = (killed / "w/parts.jsonl").read_text().splitlines()
    assert [json.loads(p)["to_step"] for p in parts] == [6]
    finish(cmd(killed))
    finish(cmd(whole))
    assert not leftovers(killed)
    same_weights(killed / "w/colour.pt", whole / "w/colour.pt")
    steps = [json.loads(p)["to_step"] for p in (killed / "w/parts.jsonl").read_text().splitlines()]
    assert steps == [6, 12]  # each part kept once


def _episodes(journal: Path) -> list[dict]:
    lines = journal.read_text().splitlines() if journal.exists() else []
    return [json.loads(line) for line in lines]


def test_evaluate_killed_mid_run_resumes_to_the_same_results(tmp_path):
    def cmd(out):
        return command(
            "grasp_demo.evaluate", "--episodes", 3, "--seed", 11, "--n-objects", 2,
            "--pose-source", "oracle", "--workers", 1, "--out", out,
        )  # fmt: skip

    killed, whole = tmp_path / "killed", tmp_path / "whole"
    kill_when(cmd(killed), lambda: len(_episodes(killed / "episodes.jsonl")) >= 1, timeout=600)
    assert len(_episodes(killed / "episodes.jsonl")) < 3
    finish(cmd(killed))
    finish(cmd(whole))
    assert not leftovers(killed)

    def outcomes(out):  # every episode once, with the same picks; wall times aside
        eps = sorted(_episodes(out / "episodes.jsonl"), key=lambda e: e["config"]["seed"])
        return [
            (e["config"]["seed"], [(p["object"], p["outcome"], p["attempts"]) for p in e["picks"]])
            for e in eps
        ]

    assert outcomes(killed) == outcomes(whole) and len(outcomes(whole)) == 3

    def results(out):  # the report's figures, wall times aside
        r = json.loads((out / "grasp_results.json").read_text())["results"]
        timing = ("seconds_per_episode", "look_seconds_per_episode")
        return {src: {k: v for k, v in row.items() if k not in timing} for src, row in r.items()}

    assert results(killed) == results(whole)
