import pytest

from scenes.errors import SceneError
from scenes.objects.registry import YCB_VIDEO_OBJECTS, get_object, object_names

SYMMETRIC = {
    "024_bowl",
    "036_wood_block",
    "051_large_clamp",
    "052_extra_large_clamp",
    "061_foam_brick",
}


def test_twenty_one_objects_with_dataset_ids_in_order():
    assert [o.id for o in YCB_VIDEO_OBJECTS] == list(range(1, 22))
    assert len(set(object_names())) == 21


def test_the_five_symmetric_objects():
    assert {o.name for o in YCB_VIDEO_OBJECTS if o.symmetric} == SYMMETRIC


def test_lookup_by_name_short_name_and_id():
    assert get_object("025_mug") is get_object("mug") is get_object(14)
    assert get_object("mug").mass_kg == pytest.approx(0.118)
    assert get_object("003_cracker_box").size_m == pytest.approx((0.060, 0.158, 0.210))


@pytest.mark.parametrize("key", ["026_cup", "can", 0, 22])
def test_unknown_object_names_the_known_ones(key):
    with pytest.raises(SceneError, match="unknown object"):
        get_object(key)
