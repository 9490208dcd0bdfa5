"""Stable names of the Panda's elements, shared by the embedded and the Menagerie model."""

from __future__ import annotations

import numpy as np

ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))
FINGER_JOINTS = ("finger_joint1", "finger_joint2")
ARM_ACTUATORS = tuple(f"actuator{i}" for i in range(1, 8))
GRIPPER_ACTUATOR = "actuator8"
LINKS = tuple(f"link{i}" for i in range(8))
HAND = "hand"
FINGERS = ("left_finger", "right_finger")
GRAVCOMP_BODIES = LINKS[1:] + (HAND,) + FINGERS
TCP_SITE = "ee_site"
HOME_KEY = "home"
FINGER_TENDON = "split"
# The vacuum cup that may replace the Franka hand (scenes.robot.suction_cup).
SUCTION_TOOL = "suction_tool"
SUCTION_CUP = "suction_cup"
SUCTION_ACTUATOR = "suction"
HANDS = ("franka", "suction")
# The Panda models a scene can be built with (scenes.robot.robots).
ROBOTS = ("embedded", "menagerie")
# The RGB-D camera on the flange (scenes.robot.hand_camera), whichever tool it carries.
HAND_CAMERA = "hand_rgbd"
HAND_CAMERA_BODY = "hand_camera"

# Franka's ready pose with the fingers open (panda.md).
HOME_ARM_QPOS = np.array([0.0, 0.0, 0.0, -np.pi / 2, 0.0, np.pi / 2, -np.pi / 4])
FINGER_OPEN = 0.04  # metres per finger: the hand opens to 8 cm
GRIPPER_CTRL_OPEN = 255.0  # actuator8's range, as in the Menagerie: 0 closed, 255 open
