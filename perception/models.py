"""Build a network from its architecture name and plain-dict configuration (as checkpoints hold)."""

from __future__ import annotations

import dataclasses

from torch import nn

from perception.nn.densefusion import DenseFusion, DenseFusionConfig
from perception.nn.encoder import EncoderConfig
from perception.nn.refiner import Refiner, RefinerConfig
from perception.nn.wposenet import WPoseNet, WPoseNetConfig

ARCHITECTURES = {
    "wposenet": (WPoseNet, WPoseNetConfig),
    "densefusion": (DenseFusion, DenseFusionConfig),
    "refiner": (Refiner, RefinerConfig),
}
ESTIMATORS = ("wposenet", "densefusion")


def config_to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def config_from_dict(architecture: str, d: dict):
    _, cls = ARCHITECTURES[architecture]
    d = dict(d)
    if "encoder" in d:
        d["encoder"] = EncoderConfig(**d["encoder"])
    for key in ("sa_points",):
        if key in d:
            d[key] = tuple(d[key])
    return cls(**d)


def build(architecture: str, config: dict) -> nn.Module:
    if architecture not in ARCHITECTURES:
        raise ValueError(
            f"unknown architecture {architecture!r}; known: {', '.join(ARCHITECTURES)}"
        )
    net_cls, _ = ARCHITECTURES[architecture]
    return net_cls(config_from_dict(architecture, config))
