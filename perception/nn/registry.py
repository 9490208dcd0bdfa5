"""Every network by its architecture name: built from the plain-dict configuration checkpoints
hold, and `load`, the one way a checkpoint becomes a network."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import torch
from torch import nn

from perception.nn import checkpoint
from perception.nn.architectures import ESTIMATORS, TRAINABLE  # noqa: F401  (re-exported)
from perception.nn.colour_coordinates import ColourCoordinates, ColourCoordinatesConfig
from perception.nn.densefusion import DenseFusion, DenseFusionConfig
from perception.nn.encoder import EncoderConfig
from perception.nn.refiner import Refiner, RefinerConfig
from perception.nn.segnet import SegNet, SegNetConfig
from perception.nn.wposenet import WPoseNet, WPoseNetConfig
from scenes.profiling import timed

ARCHITECTURES = {
    "wposenet": (WPoseNet, WPoseNetConfig),
    "densefusion": (DenseFusion, DenseFusionConfig),
    "refiner": (Refiner, RefinerConfig),
    "colour_coordinates": (ColourCoordinates, ColourCoordinatesConfig),
    SegNet.architecture: (SegNet, SegNetConfig),
}


def config_to_dict(cfg) -> dict:
    return dataclasses.asdict(cfg)


def config_from_dict(architecture: str, d: dict):
    _, cls = ARCHITECTURES[architecture]
    if cls is SegNetConfig:
        return SegNetConfig.from_dict(d)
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


@timed("loading networks")
def load(
    path: str | Path,
    architectures: str | tuple[str, ...] | None = None,
    device: str | torch.device = "cpu",
) -> tuple[nn.Module, dict]:
    """The network a checkpoint holds, in eval mode on `device`, and the checkpoint (its
    configuration, objects and training settings). `architectures` refuses any other kind."""
    ckpt = checkpoint.load(Path(path), architectures, map_location=device)
    net = build(ckpt["architecture"], ckpt["config"]).to(device)
    net.load_state_dict(ckpt["model"])
    return net.eval(), ckpt
