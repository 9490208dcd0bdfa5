"""Where a recording goes: an .rrd file, a viewer spawned for it, or a running viewer, with the
command-line options of rerun's own script helpers (`rr.script_add_args`)."""

from __future__ import annotations

from pathlib import Path

import rerun as rr

from grasp_demo.recording.options import RecordingOptions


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
