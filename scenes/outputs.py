"""Commands never overwrite what a user has, and leave nothing half written: the check every
command runs before writing, the clean-up of what a killed writer left, and the command line a
report records so that anyone can run it again."""

from __future__ import annotations

import os
import shlex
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


def command_line(argv: list[str] | None = None) -> str:
    """The command that is running, as one can type it again: `python -m MODULE ARGS` when it
    was started with `-m` (whose argv[0] is the module's file path on this machine), else
    argv as given."""
    argv = list(sys.argv if argv is None else argv)
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    if spec is not None and spec.name and argv:
        module = spec.name.removesuffix(".__main__")
        return shlex.join(["python", "-m", module, *argv[1:]])
    return shlex.join(argv)
