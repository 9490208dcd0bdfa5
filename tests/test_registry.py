import pytest
from conftest import SHARED

from scenes.errors import SceneError
from scenes.objects.registry import YCB_VIDEO_OBJECTS, get_object


def _reference_rows() -> list[list[str]]:
    """The table of ../shared/reference/ycb-video-objects.md: id, name, shape, size, mass, sym."""
    path = SHARED / "reference" / "ycb-video-objects.md"
    if not path.exists():
        pytest.skip(f"the object reference is not at {path}")
    rows = [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in path.read_text().splitlines()
        if line.startswith("| ") and line.split("|")[1].strip().isdigit()
    ]
    assert len(rows) == 21
    return rows


def test_ids_names_and_symmetries_are_those_of_the_reference():
    ref = _reference_rows()
    assert [(o.id, o.name) for o in YCB_VIDEO_OBJECTS] == [(int(r[0]), r[1]) for r in ref]
    assert {o.name for o in YCB_VIDEO_OBJECTS if o.symmetric} == {
        r[1] for r in ref if r[5] == "sym"
    }
    assert [o.mass_kg for o in YCB_VIDEO_OBJECTS] == pytest.approx(
        [float(r[4]) / 1000 for r in ref]
    )


def test_lookup_by_name_short_name_and_id():
    assert get_object("025_mug") is get_object("mug") is get_object(14)
    assert get_object("mug").mass_kg == pytest.approx(0.118)
    assert get_object("003_cracker_box").size_m == pytest.approx((0.060, 0.158, 0.210))


@pytest.mark.parametrize("key", ["026_cup", "can", 0, 22])
def test_unknown_object_names_the_known_ones(key):
    with pytest.raises(SceneError, match="unknown object"):
        get_object(key)
