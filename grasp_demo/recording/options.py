"""Where an episode's recording goes (`RecordingOptions`) and the command-line options that say
it: rerun's script options (as `rr.script_add_args` defines them) and --spawn, declared here so
that a command reads them before rerun loads."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path


@dataclass(frozen=True)
class RecordingOptions:
    save: Path | None = None  # an .rrd file (never overwritten)
    spawn: bool = False  # start a viewer and stream to it
    connect: str | None = None  # stream to a running viewer at this URL ("" for rerun's default)

    @property
    def enabled(self) -> bool:
        return self.save is not None or self.spawn or self.connect is not None


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """rerun's script options (--headless, --connect, --url, --save, --serve, --stdout), and
    --spawn; `--record` stays as the older name of --save."""
    parser.add_argument("--headless", action="store_true", help="show no viewer")
    parser.add_argument(
        "--connect", action="store_true", help="stream to a running rerun viewer (see --url)"
    )
    parser.add_argument("--serve", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--url", type=str, default=None, help="the viewer's rerun URL")
    parser.add_argument("--save", type=str, default=None, help="the .rrd file to write")
    parser.add_argument("--stdout", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument(
        "--spawn", action="store_true", help="start a rerun viewer and stream to it"
    )
    parser.add_argument("--record", dest="save", type=str, help=argparse.SUPPRESS)
    parser.add_argument("--no-record", action="store_true", help="write no recording at all")
