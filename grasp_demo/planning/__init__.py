"""Grasp planning: each hand's candidates on an object, the planner that moves them into the
world and checks them for collisions and reach, the grasps that hold whichever pose is right,
and which object of a heap to take next."""
