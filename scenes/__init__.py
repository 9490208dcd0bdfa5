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
import importlib

from scenes.errors import SceneError

# The scenes by name. Each builder is imported only when a scene is built, so that a command
# can check its arguments against these names before MuJoCo loads.
SCENE_NAMES = ("ycb_table",)
# What the package exports, and the module each comes from: imported on first use (PEP 562),
# for the same reason.
_EXPORTS = {
    "CameraIntrinsics": "scenes.camera",
    "DepthNoiseModel": "scenes.depth_noise",
    "Frame": "scenes.frame",
    "ObjectGroundTruth": "scenes.frame",
    "ObjectSet": "scenes.objects.object_set",
    "Randomization": "scenes.randomization",
    "Scene": "scenes.scene",
    "YcbTableConfig": "scenes.ycb_table",
}


def _builders() -> dict:
    from scenes.ycb_table import YcbTableConfig, build_ycb_table

    return {"ycb_table": (build_ycb_table, YcbTableConfig)}


def __getattr__(name: str):
    if name == "SCENES":  # name -> (builder, config class)
        value = _builders()
    elif name in _EXPORTS:
        value = getattr(importlib.import_module(_EXPORTS[name]), name)
    else:
        raise AttributeError(f"module 'scenes' has no attribute {name!r}")
    globals()[name] = value
    return value


def check_scene(name: str) -> str:
    """`name` if it is a scene, else a SceneError naming the scenes there are."""
    if name not in SCENE_NAMES:
        raise SceneError(f"unknown scene {name!r}; available scenes: {', '.join(SCENE_NAMES)}")
    return name


def build_scene(
    name: str = "ycb_table",
    seed: int = 0,
    models=None,
    **options,
):
    """Build a scene by name (a `scenes.scene.Scene`). `models` is a YCB-Video-layout folder
    (default: the embedded set) or an ObjectSet; `options` are fields of the scene's config,
    e.g. n_objects=5, robot="menagerie"."""
    from scenes.objects.object_set import ObjectSet
    from scenes.profiling import phase

    check_scene(name)
    builder, config_cls = _builders()[name]
    known = {f.name for f in dataclasses.fields(config_cls)}
    unknown = sorted(set(options) - known)
    if unknown:
        raise SceneError(
            f"{name} has no option {', '.join(unknown)}; its options: {', '.join(sorted(known))}"
        )
    with phase("scene build"):
        object_set = models if isinstance(models, ObjectSet) else ObjectSet.load(models)
        return builder(seed=seed, object_set=object_set, config=config_cls(**options))


__all__ = [
    "SCENES",
    "SCENE_NAMES",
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
    "check_scene",
]
