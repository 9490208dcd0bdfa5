"""Checkpoints: plain tensors and containers (loadable with weights_only=True: data, never code),
written atomically, with the architecture, its configuration and the object set they serve."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import torch

from perception.errors import CheckpointError
from scenes.outputs import remove_stale_temporaries

FORMAT = "wposenet-grasp/1"


def save(path: Path, payload: dict) -> None:
    """Write to a temporary file in the same folder, fsync, then rename: never half-written."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    remove_stale_temporaries(path.parent, f".{path.name}")  # a killed writer's
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    with open(tmp, "wb") as f:
        torch.save({"format": FORMAT, **payload}, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def load(
    path: Path,
    architecture: str | tuple[str, ...] | None = None,
    map_location: str | torch.device = "cpu",
) -> dict:
    path = Path(path)
    if not path.exists():
        raise CheckpointError(
            f"checkpoint {path} does not exist; train one with "
            "python -m perception.train or pass another path"
        )
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # torch raises several types for damaged or foreign files
        # Not torch's own message: it advises weights_only=False, which runs whatever code a
        # file holds, and no one should do that for a file they did not make.
        raise CheckpointError(
            f"{path} is not a checkpoint this project wrote (torch cannot read it as saved "
            "weights): pass a .pt file from python -m perception.train, or none for the "
            "shipped weights"
        ) from exc
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        raise CheckpointError(f"{path} is not a {FORMAT} checkpoint")
    if architecture is not None:
        allowed = (architecture,) if isinstance(architecture, str) else architecture
        if ckpt.get("architecture") not in allowed:
            raise CheckpointError(
                f"{path} holds a {ckpt.get('architecture')} network, "
                f"expected {' or '.join(allowed)}"
            )
    return ckpt


def check_same_objects(a: dict, b: dict, what: str) -> None:
    """Refuse two checkpoints meant to work together (an estimator and its refiner) that serve
    different object sets."""
    if [o["id"] for o in a["objects"]] != [o["id"] for o in b["objects"]]:
        raise CheckpointError(
            f"{what}: one was trained on another object set than the other; pair checkpoints "
            "made for the same objects"
        )


def digest(path: str | Path) -> str:
    """The first 16 hex digits of the file's SHA-256: names the weights a cached result came
    from, so that new weights never meet an old cache."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()[:16]


EXPORTED = ("architecture", "config", "objects", "train", "step", "best")


def export(source: Path, target: Path, half: bool = False) -> dict:
    """Write `source`'s network, configuration, object set and how it was trained to `target`,
    without the optimiser state (shippable weights), its floating-point tensors in half
    precision if `half` (half the size; they load into a float network as they are); returns
    what was written."""
    ckpt = load(source)
    payload = {k: ckpt[k] for k in EXPORTED if k in ckpt}
    payload["model"] = {
        k: v.half() if half and v.is_floating_point() else v.clone()
        for k, v in ckpt["model"].items()
    }
    payload["history"] = [h for h in ckpt.get("history", []) if h.get("kind") == "val"]
    save(target, payload)
    return payload
