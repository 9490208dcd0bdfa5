"""The networks' names, without the networks: what commands offer as choices before torch loads
(`perception.nn.registry` maps each name to its class)."""

from __future__ import annotations

ESTIMATORS = ("wposenet", "densefusion")
TRAINABLE = (*ESTIMATORS, "colour_coordinates")  # --model of perception.train
