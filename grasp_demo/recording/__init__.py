"""Episode recordings with rerun: what is logged (`recorder`), the layout it opens in (`layout`),
where it goes (`options`, `sinks`) and reading it back (`reader`).

The names below load on first use, so that `options` can be read without rerun."""

from __future__ import annotations

import importlib

_EXPORTS = {
    "Recorder": "grasp_demo.recording.recorder",
    "RecordingContents": "grasp_demo.recording.reader",
    "read_recording": "grasp_demo.recording.reader",
    "RecordingOptions": "grasp_demo.recording.options",
}


def __getattr__(name: str):
    if name not in _EXPORTS:
        raise AttributeError(f"module 'grasp_demo.recording' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


__all__ = ["Recorder", "RecordingContents", "RecordingOptions", "read_recording"]
