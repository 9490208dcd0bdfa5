"""The official MuJoCo Menagerie Panda, via the mujoco-menagerie package, with grasp settings."""

from __future__ import annotations

import os

import mujoco

from scenes.errors import SceneError
from scenes.robot import grasp_settings

MENAGERIE_NAME = "franka_emika_panda"


def menagerie_panda_path() -> str:
    """Path of the Menagerie's panda.xml; honours MENAGERIE_ROOT."""
    import mujoco_menagerie

    try:
        return str(mujoco_menagerie.get(MENAGERIE_NAME).xml("panda"))
    except Exception as exc:  # the package raises several types, downloads included
        root = os.environ.get("MENAGERIE_ROOT")
        where = f"MENAGERIE_ROOT={root}" if root else "MENAGERIE_ROOT is not set"
        raise SceneError(
            f"cannot load the Menagerie Panda ({where}): {exc}. Set MENAGERIE_ROOT to a "
            f"folder holding {MENAGERIE_NAME}/, or use --robot embedded"
        ) from exc


def build_menagerie_panda_spec(
    settings: grasp_settings.GraspSettings = grasp_settings.DEFAULT,
) -> mujoco.MjSpec:
    spec = mujoco.MjSpec.from_file(menagerie_panda_path())
    grasp_settings.apply(spec, settings)
    return spec
