"""The Franka Panda: an embedded model written from its kinematics, or the Menagerie's.

`build_robot_spec` (in `scenes.robot.robots`) is imported on first use, so that `names` and the
robots' vocabulary load without MuJoCo.
"""

from __future__ import annotations


def __getattr__(name: str):
    if name in ("ROBOTS", "build_robot_spec"):
        from scenes.robot import robots

        return getattr(robots, name)
    raise AttributeError(f"module 'scenes.robot' has no attribute {name!r}")


__all__ = ["ROBOTS", "build_robot_spec"]
