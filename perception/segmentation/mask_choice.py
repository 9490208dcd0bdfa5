"""Which masks fit an object set: the shipped network's classes for the objects it was trained
on (the embedded set), regions of its foreground named by the models for any other set, whose
textures it never saw (docs/segmentation.md, "Appearances it never saw"). Light, so that the
commands settle it while reading their arguments."""

from __future__ import annotations

from pathlib import Path

MASK_SOURCES = ("learned", "instances", "oracle")


def default_masks(models: Path | None) -> tuple[str, str]:
    """(mask source, why) for the object set in `models` (None: the embedded set)."""
    if models is None:
        return "learned", "the embedded objects, which the segmentation network was trained on"
    return "instances", f"{models} holds models the segmentation network was not trained on"


def choose_masks(asked: str | None, models: Path | None) -> tuple[str, str]:
    """The mask source `asked` for (--masks), else the one that fits the object set; with why."""
    if asked is not None:
        if asked not in MASK_SOURCES:
            choices = ", ".join(MASK_SOURCES)
            raise ValueError(f"unknown mask source {asked!r}; choose one of {choices}")
        return asked, "as asked (--masks)"
    return default_masks(models)
