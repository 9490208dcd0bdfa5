import json

from perception.training.run_log import RunLog


def test_history_is_logged_and_best_follows_the_score(tmp_path):
    log, saved = RunLog(tmp_path), []
    log.add({"kind": "val", "step": 1, "score": 0.5})
    log.checkpoint(saved.append, 0.5)
    log.checkpoint(saved.append, 0.4)  # worse: only last.pt
    log.checkpoint(saved.append, 0.6)
    assert saved == ["best.pt", "last.pt", "last.pt", "best.pt", "last.pt"]
    assert log.best == 0.6
    lines = (tmp_path / "log.jsonl").read_text().splitlines()
    assert [json.loads(x)["step"] for x in lines] == [1]


def test_without_validation_the_latest_is_the_best(tmp_path):
    saved = []
    RunLog(tmp_path).checkpoint(saved.append, None)
    assert saved == ["best.pt", "last.pt"]


def test_a_restart_keeps_only_the_checkpointed_history(tmp_path):
    log, saved = RunLog(tmp_path), []
    log.add({"kind": "val", "step": 1})
    log.checkpoint(saved.append, 0.5)
    history = list(log.history)
    log.add({"kind": "train", "step": 2})  # logged after the checkpoint, then the run stops
    RunLog(tmp_path, history).restart()  # resumed from the checkpoint: step 2 will come again
    lines = (tmp_path / "log.jsonl").read_text().splitlines()
    assert [json.loads(x)["step"] for x in lines] == [1]
