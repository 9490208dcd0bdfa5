"""Where an evaluation's episodes run: the same seeds give the same episodes on Ray actors as in
local processes, and an actor killed mid-episode costs a retry, never a lost or doubled one."""

from __future__ import annotations

import json
import os
import signal
import threading
import time
from pathlib import Path

import pytest

from grasp_demo import evaluate
from grasp_demo.episodes.worker import ray_workers_in_an_episode
from grasp_demo.evaluation.grasp_success import JOURNAL, EvaluationConfig, run_episodes

pytestmark = pytest.mark.slow
ray = pytest.importorskip("ray")

ARGS = ["--episodes", "2", "--seed", "11", "--n-objects", "1", "--masks", "oracle"]
ARGS += ["--pose-source", "oracle", "icp+verify", "--workers", "2"]


def _outcomes(report: Path) -> tuple[list, dict]:
    """The episodes as simulated (less wall times) and the report's results (less its rate)."""
    saved = json.loads(report.read_text())
    episodes = []
    for ep in saved["episodes"]:
        picks = [{k: v for k, v in p.items() if k != "seconds"} for p in ep["picks"]]
        episodes.append((ep["config"], ep["on_table"], picks))
    results = {
        s: {k: v for k, v in r.items() if k != "seconds_per_episode"}
        for s, r in saved["results"].items()
    }
    return episodes, results


def test_ray_actors_give_the_episodes_and_report_of_local_processes(tmp_path):
    assert evaluate.main([*ARGS, "--out", str(tmp_path / "local")]) == 0
    assert evaluate.main([*ARGS, "--ray", "--out", str(tmp_path / "ray")]) == 0
    local = _outcomes(tmp_path / "local" / "grasp_results.json")
    on_ray = _outcomes(tmp_path / "ray" / "grasp_results.json")
    assert len(local[0]) == 4 and local == on_ray


def test_a_worker_killed_mid_episode_is_retried_and_its_episode_logged_once(tmp_path):
    killed: list[int] = []

    def kill_one() -> None:
        deadline = time.monotonic() + 120
        while not killed and time.monotonic() < deadline:
            pids = ray_workers_in_an_episode()
            if pids:
                time.sleep(1.0)  # well inside the episode, past its scene's build
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.2)

    killer = threading.Thread(target=kill_one, daemon=True)
    killer.start()
    journal = tmp_path / JOURNAL
    cfg = EvaluationConfig(
        episodes=3, seed=11, n_objects=1, masks="oracle", workers=2, ray="local", progress=False
    )
    episodes = run_episodes(cfg, journal)
    killer.join()
    assert killed, "no Ray worker was seen running an episode"
    seeds = [json.loads(line)["config"]["seed"] for line in journal.read_text().splitlines()]
    assert sorted(seeds) == [11, 12, 13]  # each once: the killed one retried, none doubled
    assert [e["config"]["seed"] for e in episodes] == [11, 12, 13]
