"""Commands never overwrite what a user has: the check every command runs before writing."""

from __future__ import annotations

import sys
from pathlib import Path


def refuse_overwrite(folder: Path, names: tuple[str, ...], force: bool) -> bool:
    """True (and a message on stderr) when `folder` already holds any of `names` and `force`
    was not given, or when `folder` is a file; the command should then exit with status 2."""
    if Path(folder).exists() and not Path(folder).is_dir():
        print(
            f"error: {folder} is a file, not a folder: give --out a folder (new or earlier)",
            file=sys.stderr,
        )
        return True
    existing = [n for n in names if (Path(folder) / n).exists()]
    if existing and not force:
        print(
            f"error: {folder} already holds {', '.join(existing)}; pass --force to overwrite "
            "or choose another output folder",
            file=sys.stderr,
        )
        return True
    return False
