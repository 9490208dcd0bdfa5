"""The placements by name and how many objects each holds: what a command checks its arguments
against before the world (MuJoCo, the meshes) is loaded. The placements themselves are in
`scenes.placements`."""

from __future__ import annotations

from scenes.errors import SceneError

PLACEMENTS = ("drop", "upright", "pile", "packed")
CLUTTER = ("pile", "packed")  # the clutter-removal placements
# How many objects a placement holds when none is asked for, and at most (None: as many as the
# object set has and fit apart). The clutter placements' range is the protocol's (8-12
# objects, as VGN's piles); the workspace takes no more than 12 of the YCB-Video objects heaped
# or packed.
DEFAULT_OBJECTS = {"drop": 5, "upright": 5, "pile": 10, "packed": 10}
MAX_OBJECTS: dict[str, int | None] = {"drop": None, "upright": None, "pile": 12, "packed": 12}


def check_placement(placement: str, n_objects: int | None) -> int:
    """The number of objects for `placement` (its default where `n_objects` is None); a
    SceneError naming the choices for an unknown placement or a count that does not fit."""
    if placement not in PLACEMENTS:
        raise SceneError(f"unknown placement {placement!r}; choose one of {', '.join(PLACEMENTS)}")
    n = DEFAULT_OBJECTS[placement] if n_objects is None else n_objects
    most = MAX_OBJECTS[placement]
    if n < 1 or (most is not None and n > most):
        choose = f"1 to {most}" if most is not None else "at least 1"
        raise SceneError(
            f"--n-objects {n} does not fit the {placement} placement: choose {choose} "
            f"(default {DEFAULT_OBJECTS[placement]})"
        )
    return n
