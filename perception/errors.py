"""Errors raised for bad input to perception: each names the problem and the fix. Commands turn
them into a message and exit status 2; library code never exits."""

from __future__ import annotations


class PerceptionError(ValueError):
    """Data, a configuration or a request that perception cannot use as given."""


class CheckpointError(PerceptionError):
    """A checkpoint that is missing, damaged, or of another architecture or object set."""


class TrainingError(PerceptionError):
    """A run that cannot start as asked: another run in its folder, too little data."""
