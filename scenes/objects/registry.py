"""The 21 YCB-Video objects: names, dataset ids, sizes, masses and symmetry flags.

Sizes are the outer dimensions of the physical objects (Calli et al. 2015) as
used by the YCB-Video dataset; the procedural proxies are built to match them.
"""

from __future__ import annotations

from dataclasses import dataclass

from scenes.errors import SceneError


@dataclass(frozen=True)
class ObjectInfo:
    """Published facts about one object."""

    id: int
    name: str
    shape: str
    size_mm: tuple[float, float, float]  # outer extent along the model's x, y, z
    mass_g: float
    symmetric: bool

    @property
    def size_m(self) -> tuple[float, float, float]:
        return tuple(s / 1000.0 for s in self.size_mm)  # type: ignore[return-value]

    @property
    def mass_kg(self) -> float:
        return self.mass_g / 1000.0


# Each size is (x, y, z) in the proxy's own frame: z is the object's "up" when
# it stands as photographed, x its thinnest horizontal dimension.
YCB_VIDEO_OBJECTS: tuple[ObjectInfo, ...] = (
    ObjectInfo(1, "002_master_chef_can", "cylinder", (102, 102, 139), 414, False),
    ObjectInfo(2, "003_cracker_box", "box", (60, 158, 210), 411, False),
    ObjectInfo(3, "004_sugar_box", "box", (38, 89, 175), 514, False),
    ObjectInfo(4, "005_tomato_soup_can", "cylinder", (66, 66, 101), 349, False),
    ObjectInfo(5, "006_mustard_bottle", "bottle", (50, 85, 175), 603, False),
    ObjectInfo(6, "007_tuna_fish_can", "cylinder", (85, 85, 33), 171, False),
    ObjectInfo(7, "008_pudding_box", "box", (35, 110, 89), 187, False),
    ObjectInfo(8, "009_gelatin_box", "box", (28, 85, 73), 97, False),
    ObjectInfo(9, "010_potted_meat_can", "rounded_box", (50, 97, 82), 370, False),
    ObjectInfo(10, "011_banana", "banana", (36, 190, 36), 66, False),
    ObjectInfo(11, "019_pitcher_base", "pitcher", (108, 108, 235), 178, False),
    ObjectInfo(12, "021_bleach_cleanser", "bottle", (65, 98, 250), 1131, False),
    ObjectInfo(13, "024_bowl", "bowl", (159, 159, 53), 147, True),
    ObjectInfo(14, "025_mug", "mug", (80, 80, 82), 118, False),
    ObjectInfo(15, "035_power_drill", "drill", (46, 184, 187), 895, False),
    ObjectInfo(16, "036_wood_block", "box", (85, 85, 200), 729, True),
    ObjectInfo(17, "037_scissors", "scissors", (87, 200, 14), 82, False),
    ObjectInfo(18, "040_large_marker", "marker", (18, 18, 121), 16, False),
    ObjectInfo(19, "051_large_clamp", "clamp", (125, 165, 32), 125, True),
    ObjectInfo(20, "052_extra_large_clamp", "clamp", (165, 213, 37), 202, True),
    ObjectInfo(21, "061_foam_brick", "box", (50, 75, 50), 28, True),
)

_BY_NAME = {o.name: o for o in YCB_VIDEO_OBJECTS}
_BY_ID = {o.id: o for o in YCB_VIDEO_OBJECTS}


def object_names() -> list[str]:
    return [o.name for o in YCB_VIDEO_OBJECTS]


def get_object(key: str | int) -> ObjectInfo:
    """Look an object up by YCB-Video name ("025_mug"), short name ("mug") or id."""
    if isinstance(key, int):
        if key in _BY_ID:
            return _BY_ID[key]
        raise SceneError(f"unknown object id {key}: YCB-Video ids are 1..21")
    if key in _BY_NAME:
        return _BY_NAME[key]
    matches = [o for o in YCB_VIDEO_OBJECTS if o.name.split("_", 1)[1] == key]
    if len(matches) == 1:
        return matches[0]
    raise SceneError(f"unknown object {key!r}; known objects: {', '.join(object_names())}")
