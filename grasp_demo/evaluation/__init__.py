"""Grasping measured: success over many seeded episodes, and the hands' grasp coverage."""
