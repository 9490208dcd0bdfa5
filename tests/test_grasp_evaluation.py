"""The grasp evaluation's journal: a stopped evaluation resumes where it stopped and never mixes
in the episodes of another evaluation."""

import json
import sys
from dataclasses import replace

import pytest

from grasp_demo import evaluate
from grasp_demo.episodes.second_look import MEAN_MARGIN
from grasp_demo.evaluation.grasp_success import (
    JOURNAL,
    EvaluationConfig,
    confidence_after_look,
    label,
    markdown,
    paired_attempts,
    read_journal,
    run_episodes,
    smallest_margin,
    views_of,
)
from perception.verification.multiview import mean_margin

pytestmark = pytest.mark.slow

ONE_OBJECT = dict(episodes=2, seed=11, n_objects=1, masks="oracle", workers=1, progress=False)


def _sim(episode: dict) -> list[dict]:
    return [{k: v for k, v in p.items() if k != "seconds"} for p in episode["picks"]]


def test_a_stopped_evaluation_resumes_without_rerunning_finished_episodes(tmp_path):
    journal = tmp_path / JOURNAL
    first = run_episodes(EvaluationConfig(**ONE_OBJECT), journal)
    assert [e["config"]["seed"] for e in first] == [11, 12]
    # A stop during the second episode: its line cut short, the first one whole.
    lines = journal.read_text().splitlines()
    journal.write_text(lines[0] + "\n" + lines[1][:40])
    resumed = run_episodes(EvaluationConfig(**ONE_OBJECT), journal)
    assert resumed[0] == first[0]  # read back, not run again (its wall time is the same)
    assert resumed[1]["config"] == first[1]["config"]
    # The same seed, the same episode (up to the wall-clock seconds each pick took).
    assert _sim(resumed[1]) == _sim(first[1])
    assert resumed[1]["wall_seconds"] != first[1]["wall_seconds"]  # this one was run again
    # the cut line is gone, not glued to the episode written after it
    lines = journal.read_text().splitlines()
    assert len(lines) == 2 and all(json.loads(line) for line in lines)


def test_a_journal_of_another_evaluation_is_refused_by_name(tmp_path, capsys):
    journal = tmp_path / JOURNAL
    run_episodes(EvaluationConfig(**{**ONE_OBJECT, "episodes": 1}), journal)
    other = EvaluationConfig(**{**ONE_OBJECT, "episodes": 1, "placement": "upright"})
    with pytest.raises(ValueError, match="another evaluation .*placement 'drop'.*--force"):
        read_journal(journal, other.episode_configs())
    args = ["--episodes", "1", "--seed", "11", "--n-objects", "1", "--masks", "oracle"]
    args += ["--workers", "1", "--placement", "upright", "--out", str(tmp_path)]
    assert evaluate.main(args) == 2
    assert "another evaluation" in capsys.readouterr().err
    assert len(journal.read_text().splitlines()) == 1  # left as it was
    # --force starts over: the journal then holds this evaluation's episode only.
    assert evaluate.main([*args, "--force"]) == 0
    (line,) = journal.read_text().splitlines()
    assert json.loads(line)["config"]["placement"] == "upright"
    assert (tmp_path / "grasp_results.md").exists()


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--episodes", "0"], "--episodes must be at least 1"),
        (["--workers", "0"], "--workers must be at least 1"),
        (["--pose-source", "oracle", "magic"], "invalid choice: 'magic'"),
        (["--look-margin", "0.2"], "pass --second-look with them"),
        (["--second-look", "--look-margin", "-0.1"], "at least 0"),
        (["--looks", "3"], "pass --second-look with them"),
        (["--second-look", "--looks", "0"], "--looks must be at least 1"),
        (["--second-look", "--no-hand-camera"], "looks with the hand camera"),
        (["--compare-second-look"], "give a verified pose source"),
        (["--pose-source", "icp+verify", "--no-second-look", "--compare-second-look"], "drop"),
    ],
)
def test_impossible_input_is_refused_before_anything_starts(tmp_path, capsys, argv, message):
    with pytest.raises(SystemExit) as e:
        evaluate.main([*argv, "--out", str(tmp_path / "out")])
    assert e.value.code == 2 and message in capsys.readouterr().err
    assert not (tmp_path / "out").exists()  # nothing ran, nothing written


def test_an_unusable_ray_cluster_is_refused_before_anything_starts(
    tmp_path, capsys, monkeypatch, closed_port
):
    out = str(tmp_path / "out")
    with pytest.raises(SystemExit) as e:
        evaluate.main(["--ray", f"127.0.0.1:{closed_port}", "--out", out])
    assert e.value.code == 2 and "no Ray cluster answers at 127.0.0.1" in capsys.readouterr().err
    monkeypatch.setitem(sys.modules, "ray", None)  # as without the optional extra
    with pytest.raises(SystemExit) as e:
        evaluate.main(["--ray", "--out", out])
    assert e.value.code == 2 and 'pip install -e ".[cluster]"' in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_second_look_runs_each_verified_source_with_and_without_it_on_the_same_seeds():
    cfg = EvaluationConfig(
        episodes=3,
        seed=7,
        pose_sources=("oracle", "icp+verify"),
        second_look=True,
        compare_look=True,
    )
    jobs = [(j.pose_source, j.second_look, j.seed) for j in cfg.episode_configs()]
    assert jobs == [("oracle", False, s) for s in (7, 8, 9)] + [
        ("icp+verify", look, s) for look in (False, True) for s in (7, 8, 9)
    ]
    alone = replace(cfg, compare_look=False)  # the default: the verified source looks
    jobs = [(j.pose_source, j.second_look, j.seed) for j in alone.episode_configs()]
    assert jobs == [("oracle", False, s) for s in (7, 8, 9)] + [
        ("icp+verify", True, s) for s in (7, 8, 9)
    ]
    assert label({"pose_source": "icp+verify", "second_look": True}) == "icp+verify + second look"
    assert label({"pose_source": "oracle"}) == "oracle"  # journals from before the option


def test_a_look_margin_is_part_of_the_episodes_it_ran(tmp_path):
    cfg = EvaluationConfig(
        episodes=1, pose_sources=("icp+verify",), second_look=True, compare_look=True
    )
    plain, looked = (j.plain() for j in cfg.episode_configs())
    assert "look_margin" not in plain and looked["look_margin"] == MEAN_MARGIN
    old = {k: v for k, v in looked.items() if k != "look_margin"}  # the one view's, before
    journal = tmp_path / JOURNAL
    journal.write_text(json.dumps({"config": old}) + "\n")
    with pytest.raises(ValueError, match="another evaluation"):
        read_journal(journal, cfg.episode_configs())
    other = replace(cfg, look_margin=0.2)
    plain, looked = (j.plain() for j in other.episode_configs())
    assert "look_margin" not in plain and looked["look_margin"] == 0.2
    # A journal of the default margin is another evaluation's.
    journal.write_text(json.dumps({"config": cfg.episode_configs()[1].plain()}) + "\n")
    with pytest.raises(ValueError, match="another evaluation"):
        read_journal(journal, other.episode_configs())


def _looked(margin, error, explains=True, views=None):
    pick = {
        "look": "looked from a view 0.40 apart",
        "margin": margin,
        "pose_error": error,
        "explains": explains,
    }
    return pick if views is None else pick | {"views": views}


def test_each_margin_flags_the_looked_at_poses_above_it_that_explain_their_mask():
    picks = [_looked(0.5, 0.001), _looked(0.22, 0.003), _looked(0.12, 0.08), _looked(None, 0.002)]
    picks += [_looked(0.4, 0.001, explains=False), {"look": "", "margin": 0.9, "pose_error": 0.0}]
    picks += [
        {
            "look": "no reachable view tells the poses apart",
            "margin": 0.01,
            "pose_error": 0.1,
            "explains": True,
        }
    ]
    rows = confidence_after_look(picks, margins=(0.1, 0.2, 0.3))
    # Of the 5 looked at, the 4 that explain their mask; no other pose (None) passes any margin.
    assert [rows[m]["confident"]["successes"] for m in ("0.1", "0.2", "0.3")] == [4, 3, 2]
    assert {r["confident"]["n"] for r in rows.values()} == {5}
    assert [rows[m]["right"]["successes"] for m in ("0.1", "0.2", "0.3")] == [3, 3, 2]
    assert smallest_margin(rows, bound=0.4) == 0.2  # 0.1 lets the 8 cm pose through
    assert smallest_margin(rows, bound=0.98) is None  # 3 poses prove nothing at 98%
    many = confidence_after_look([_looked(0.5, 0.001)] * 200, margins=(0.3,))
    assert smallest_margin(many) == 0.3


def test_the_margin_over_the_views_falls_with_their_number():
    assert mean_margin(0.3, 1) == 0.3
    assert mean_margin(0.3, 4) == pytest.approx(0.15)
    with pytest.raises(ValueError, match="at least one view"):
        mean_margin(0.3, 0)
    # 0.2 passes over three views (0.3 / sqrt 3 = 0.17), not over two (0.21).
    picks = [
        _looked(0.2, 0.001, views=3),
        _looked(0.2, 0.001, views=2),
        _looked(0.5, 0.05, views=2),
    ]
    rows = confidence_after_look(picks, margins=(0.3,))
    assert rows[MEAN_MARGIN]["confident"]["successes"] == 2
    assert rows[MEAN_MARGIN]["right"]["successes"] == 1
    assert smallest_margin(rows, bound=0.0) == 0.3  # the rule is not one of the margins tried
    # Episodes from before the number was recorded: the views their look names.
    assert views_of({"look": "looked from a view 0.80 apart, then a view 0.79 apart"}) == 3
    assert (
        views_of({"look": "looked from a view 0.8 apart, then the hand camera did not see it"}) == 2
    )
    assert views_of({"look": "", "views": 1}) == 1


def _episode(seed: int, look: bool, picks: list[tuple[str, str, int]]) -> dict:
    config = {"pose_source": "wposenet+verify", "second_look": look, "seed": seed}
    return {
        "config": config,
        "picks": [{"object": o, "outcome": out, "attempts": n} for o, out, n in picks],
    }


def test_paired_attempts_compare_only_the_objects_both_rows_attempted():
    plain = [
        _episode(0, False, [("mug", "success", 1), ("bowl", "no grasp", 0)]),
        _episode(1, False, [("mug", "failed", 3), ("can", "success", 2)]),
    ]
    look = [
        _episode(0, True, [("mug", "success", 1), ("bowl", "failed", 3)]),
        _episode(1, True, [("mug", "success", 2), ("can", "success", 1)]),
    ]
    (pair,) = paired_attempts(plain + look)
    a, b = pair["rows"]
    assert (a, b) == ("wposenet+verify", "wposenet+verify + second look")
    assert pair["objects"] == 3  # the bowl only the look attempted
    assert (pair[a]["per_attempt"]["successes"], pair[a]["per_attempt"]["n"]) == (2, 6)
    assert (pair[b]["per_attempt"]["successes"], pair[b]["per_attempt"]["n"]) == (3, 4)
    assert pair[b]["alone"]["objects"] == 1 and pair[b]["alone"]["n"] == 3
    assert pair[a]["alone"]["objects"] == 0
    assert "| wposenet+verify / wposenet+verify + second look | 3 |" in markdown({}, "t", [pair])
    # rows on other seeds are not paired
    assert paired_attempts(plain + [_episode(7, True, [("mug", "success", 1)])]) == []
