"""Geometry of poses: pose errors (ADD, ADD-S, rotation and translation), ICP against a model."""
