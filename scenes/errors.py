"""Errors raised for bad user input: each names the problem and the fix."""

from __future__ import annotations


class SceneError(ValueError):
    """A scene, object, robot or model folder that cannot be used as given."""
