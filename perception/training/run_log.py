"""A training run's bookkeeping, shared by every trainer: its history (also appended to
RUN/log.jsonl as it grows) and which checkpoints to write after each evaluation."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path


class RunLog:
    def __init__(self, folder: Path, history: list[dict] | None = None, best: float = -1.0):
        self.folder, self.history, self.best = Path(folder), list(history or []), best

    def add(self, entry: dict) -> None:
        self.history.append(entry)
        self.folder.mkdir(parents=True, exist_ok=True)
        with open(self.folder / "log.jsonl", "a") as f:
            f.write(json.dumps(entry) + "\n")

    def restart(self) -> None:
        """Make RUN/log.jsonl hold this history only, as a run (re)starts: what a stopped run
        logged after its last checkpoint is done again, and would otherwise appear twice."""
        self.folder.mkdir(parents=True, exist_ok=True)
        tmp = self.folder / "log.jsonl.tmp"
        tmp.write_text("".join(json.dumps(e) + "\n" for e in self.history))
        os.replace(tmp, self.folder / "log.jsonl")

    def checkpoint(self, save: Callable[[str], None], score: float | None) -> None:
        """last.pt always; best.pt when `score` improved, or when there is no validation score
        (then the latest is the best we know)."""
        if score is None or score > self.best:
            if score is not None:
                self.best = score
            save("best.pt")
        save("last.pt")
