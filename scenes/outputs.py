"""Commands never overwrite what a user has, and leave nothing half written: the check every
command runs before writing, and the clean-up of what a killed writer left."""

from __future__ import annotations

import os
import shutil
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


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


def remove_stale_temporaries(folder: Path, stem: str) -> list[Path]:
    """Remove `folder/STEM.tmpPID` files and folders left by writers that were killed before
    they could rename them into place (PID no longer running); the ones removed."""
    removed = []
    for p in Path(folder).glob(f"{stem}.tmp*"):
        pid = p.name.rsplit(".tmp", 1)[1]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            shutil.rmtree(p) if p.is_dir() else p.unlink(missing_ok=True)
            removed.append(p)
    return removed
