"""Arrays computed once per model and kept on disk (collision parts, grasp sets, verification's
near-symmetries), keyed by the content they were computed from, under
$XDG_CACHE_HOME/wposenet-grasp (default ~/.cache). Deleting the folder only costs time."""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np


def cache_root() -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "wposenet-grasp"


def content_key(arrays: Iterable[np.ndarray], text: str = "", length: int = 16) -> str:
    """A hex digest of the arrays' bytes, one after the other, and `text` (the callers fix the
    dtypes, so that equal content gives an equal key)."""
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(a).tobytes())
    h.update(text.encode())
    return h.hexdigest()[:length]


def memoised(path: Path, compute: Callable[[], dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """The arrays in the .npz at `path`; else `compute()`'s, written there atomically (a stop or
    a second process never leaves half a file) and returned."""
    if path.exists():
        with np.load(path) as z:
            return {k: z[k] for k in z.files}
    arrays = compute()
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)
    return arrays
