"""What every benchmark shares: the machine it ran on, and its JSON written atomically."""

from __future__ import annotations

import json
import os
from pathlib import Path

from scenes.machine import cpu_name  # noqa: F401  (benchmarks import it from here)


def write_json(path: Path, result: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    os.replace(tmp, path)
    print(f"wrote {path}")
