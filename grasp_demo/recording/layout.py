"""The layout a recording opens in (a rerun blueprint): one large 3D view of the scene; the
camera's RGB with the masks over it and its depth; the hand camera's RGB; the time series; the
episode's summary."""

from __future__ import annotations

import numpy as np
import rerun.blueprint as rrb

from scenes.robot import names

# Where the hand camera's images are (grasp_demo.recording.recorder logs them there).
HAND_IMAGE = f"world/robot/{names.HAND_CAMERA_BODY}/image"

SCENE_VIEW = "scene"
VIEW_NAMES = (
    SCENE_VIEW,
    "camera: RGB and masks",
    "camera: depth",
    "hand camera",
    "gripper and objects",
    "summary",
)


def blueprint(look_at: np.ndarray) -> rrb.Blueprint:
    """The default layout; the 3D view looks at `look_at` (the table's centre) from the front
    right and above, where the robot, the objects and the camera are all in sight."""
    look_at = np.asarray(look_at, float)
    eye = look_at + np.array([1.1, -0.9, 0.7])
    scene = rrb.Spatial3DView(
        name=SCENE_VIEW,
        origin="world",
        # The depth is shown in its own panel; in 3D each object's observed points stand for it.
        contents=[
            "+ world/**",
            "- world/camera/image/depth",
            "- world/camera/image/segmentation",
            f"- {HAND_IMAGE}/depth",
        ],
        eye_controls=rrb.EyeControls3D(position=eye, look_target=look_at, eye_up=[0, 0, 1]),
        line_grid=False,
    )
    camera = rrb.Spatial2DView(
        name=VIEW_NAMES[1],
        origin="world/camera/image",
        contents=["+ $origin/rgb", "+ $origin/segmentation"],
    )
    depth = rrb.Spatial2DView(
        name=VIEW_NAMES[2], origin="world/camera/image", contents=["+ $origin/depth"]
    )
    hand = rrb.Spatial2DView(name=VIEW_NAMES[3], origin=HAND_IMAGE, contents=["+ $origin/rgb"])
    series = rrb.TimeSeriesView(name=VIEW_NAMES[4], origin="plots")
    summary = rrb.TextDocumentView(name=VIEW_NAMES[5], origin="episode/summary")
    return rrb.Blueprint(
        rrb.Horizontal(
            scene,
            rrb.Vertical(
                rrb.Horizontal(camera, depth, hand), series, summary, row_shares=[3, 2, 3]
            ),
            column_shares=[3, 2],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        rrb.TimePanel(state="collapsed"),
    )
