"""What every benchmark shares: the machine it ran on, and its JSON written atomically."""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from scenes.machine import cpu_name  # noqa: F401  (benchmarks import it from here)


def write_json(path: Path, result: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(result, indent=1))
    os.replace(tmp, path)
    print(f"wrote {path}")


def median_ms(fn: Callable[[], object], repeats: int, warmup: int = 5) -> float:
    """The median wall time of `fn()` over `repeats` calls after `warmup` untimed ones, ms."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1000 * float(np.median(times))


def torch_machine() -> dict:
    """The machine a torch benchmark ran on: CPU, cores, torch's and Python's versions."""
    import platform

    import torch

    return {
        "cpu": cpu_name(),
        "cores": os.cpu_count(),
        "torch": torch.__version__,
        "python": platform.python_version(),
    }
