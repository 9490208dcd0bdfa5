"""Episode recordings with rerun: what is logged (`recorder`), the layout it opens in (`layout`),
where it goes (`sinks`) and reading it back (`reader`)."""

from grasp_demo.recording.reader import RecordingContents, read_recording
from grasp_demo.recording.recorder import Recorder
from grasp_demo.recording.sinks import RecordingOptions

__all__ = ["Recorder", "RecordingContents", "RecordingOptions", "read_recording"]
