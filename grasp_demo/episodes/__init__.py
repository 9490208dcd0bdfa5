"""Grasping episodes: perceive, plan and pick (each object in turn, or clutter removal), the
pose and mask sources they see with, the second look, what they record, and the workers that
run many of them."""
