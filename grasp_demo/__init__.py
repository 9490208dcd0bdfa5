"""Grasping: grasp planning, mink IK control, episodes, evaluation, rerun recording."""

import os

# mink imports MuJoCo before `scenes` can choose its offscreen backend; choose it here too.
os.environ.setdefault("MUJOCO_GL", "egl")
