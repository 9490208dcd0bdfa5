"""MuJoCo's passive viewer beside an episode (`--viewer`), on machines with a display."""

from __future__ import annotations

import os
import sys
import time

import mujoco


def has_display() -> bool:
    if sys.platform != "linux":
        return True  # macOS and Windows always have one (macOS needs `mjpython`)
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


class LiveViewer:
    """A passive viewer window that shows the simulation's state whenever `sync` is called."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData):
        if not has_display():
            raise RuntimeError(
                "--viewer needs a display, and this machine has none (DISPLAY is not set); "
                "run without --viewer and open the recording instead (rerun FILE.rrd), or "
                "stream it to a viewer elsewhere with --connect --url URL"
            )
        import mujoco.viewer

        self._handle = mujoco.viewer.launch_passive(
            model, data, show_left_ui=False, show_right_ui=False
        )

    def sync(self) -> None:
        if self._handle.is_running():
            self._handle.sync()

    def close(self) -> None:
        # The window closes on the viewer's own thread; the offscreen renderer must not be torn
        # down before it has (both hold GL state: MuJoCo crashes otherwise).
        self._handle.close()
        deadline = time.monotonic() + 2.0
        while self._handle.is_running() and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(0.2)
