"""Where a recording goes: an .rrd file, a viewer spawned for it, or a running viewer, with the
command-line options of rerun's own script helpers (`rr.script_add_args`)."""

from __future__ import annotations

import argparse
from dataclasses import dataclass
from pathlib import Path

import rerun as rr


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
    rr.script_add_args(parser)
    parser.add_argument(
        "--spawn", action="store_true", help="start a rerun viewer and stream to it"
    )
    parser.add_argument("--record", dest="save", type=str, help=argparse.SUPPRESS)
    parser.add_argument("--no-record", action="store_true", help="write no recording at all")


def open_stream(options: RecordingOptions, application: str) -> rr.RecordingStream:
    """A recording stream writing to every sink the options name."""
    if options.save is not None and Path(options.save).exists():
        raise FileExistsError(
            f"{options.save} exists; pass another --save (recordings are never overwritten)"
        )
    stream = rr.RecordingStream(application)
    sinks: list = []
    if options.save is not None:
        Path(options.save).parent.mkdir(parents=True, exist_ok=True)
        sinks.append(rr.FileSink(str(options.save)))
    if options.spawn:
        rr.spawn(connect=False, recording=stream)  # starts the viewer; the sink below streams
        sinks.append(rr.GrpcSink())
    if options.connect is not None:
        sinks.append(rr.GrpcSink(options.connect) if options.connect else rr.GrpcSink())
    stream.set_sinks(*sinks)
    return stream
