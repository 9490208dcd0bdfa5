"""The world: YCB-Video objects, the Panda, the ycb_table scene, its RGB-D camera and ground truth.

>>> from scenes import build_scene
>>> scene = build_scene("ycb_table", seed=3, n_objects=5)
>>> frame = scene.render()
"""

from __future__ import annotations

import dataclasses
import os

# Rendering is offscreen: EGL needs no display. Set before MuJoCo is first imported;
# a MUJOCO_GL the user chose (glfw, osmesa) is kept.
os.environ.setdefault("MUJOCO_GL", "egl")
from pathlib import Path

from scenes.camera import CameraIntrinsics
from scenes.depth_noise import DepthNoiseModel
from scenes.errors import SceneError
from scenes.frame import Frame, ObjectGroundTruth
from scenes.objects.object_set import ObjectSet
from scenes.profiling import timed
from scenes.randomization import Randomization
from scenes.scene import Scene
from scenes.ycb_table import YcbTableConfig, build_ycb_table

SCENES = {"ycb_table": (build_ycb_table, YcbTableConfig)}


@timed("scene build")
def build_scene(
    name: str = "ycb_table",
    seed: int = 0,
    models: str | Path | ObjectSet | None = None,
    **options,
) -> Scene:
    """Build a scene by name. `models` is a YCB-Video-layout folder (default: the embedded set);
    `options` are fields of the scene's config, e.g. n_objects=5, robot="menagerie"."""
    if name not in SCENES:
        raise SceneError(f"unknown scene {name!r}; available scenes: {', '.join(SCENES)}")
    builder, config_cls = SCENES[name]
    known = {f.name for f in dataclasses.fields(config_cls)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise SceneError(
            f"{name} has no option {', '.join(unknown)}; its options: {', '.join(sorted(known))}"
        )
    object_set = models if isinstance(models, ObjectSet) else ObjectSet.load(models)
    return builder(seed=seed, object_set=object_set, config=config_cls(**options))


__all__ = [
    "SCENES",
    "CameraIntrinsics",
    "DepthNoiseModel",
    "Frame",
    "ObjectGroundTruth",
    "ObjectSet",
    "Randomization",
    "Scene",
    "SceneError",
    "YcbTableConfig",
    "build_scene",
]
