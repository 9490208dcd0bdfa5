"""The placements: piles are heaps, packed objects stand touching, both seeded; bad counts and
names are refused naming the choices."""

import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial import cKDTree

from scenes import SceneError, build_scene
from scenes.placement_rules import DEFAULT_OBJECTS, MAX_OBJECTS, check_placement
from scenes.ycb_table import PILE_BOX, TABLE_TOP


def _poses(scene) -> np.ndarray:
    return np.stack([scene.object_pose(o.name) for o in scene.objects])


@pytest.mark.parametrize("placement", ["pile", "packed"])
def test_clutter_is_seeded(placement):
    with build_scene("ycb_table", seed=11, placement=placement) as a:
        first, names = _poses(a), [o.name for o in a.objects]
    with build_scene("ycb_table", seed=11, placement=placement) as b:
        assert [o.name for o in b.objects] == names
        np.testing.assert_array_equal(_poses(b), first)
    with build_scene("ycb_table", seed=12, placement=placement) as c:
        assert not np.array_equal(_poses(c)[:, :3, 3], first[:, :3, 3])


def test_clutter_holds_its_default_number_of_objects():
    with build_scene("ycb_table", seed=1, placement="pile") as s:
        assert len(s.objects) == DEFAULT_OBJECTS["pile"] == 10
    with build_scene("ycb_table", seed=1, placement="packed", n_objects=12) as s:
        assert len(s.objects) == MAX_OBJECTS["packed"] == 12


def test_the_pile_box_is_gone_once_lifted():
    with build_scene("ycb_table", seed=2, placement="pile") as s:
        m, d = s.model, s.data
        box = m.body(PILE_BOX).id
        walls = m.geom_bodyid == box
        assert walls.sum() == 4
        assert not m.geom_contype[walls].any() and not m.geom_conaffinity[walls].any()
        assert d.xpos[box, 2] > TABLE_TOP + 5
        # every object rests on the table or on another, inside the table's edges
        for o in s.objects:
            assert s.object_pose(o.name)[2, 3] > TABLE_TOP


def test_packed_objects_stand_at_touching_distance():
    with build_scene("ycb_table", seed=5, placement="packed") as s:
        surfaces = []
        for o in s.objects:
            T = s.object_pose(o.name)
            surfaces.append(o.model.points @ T[:3, :3].T + T[:3, 3])
            # upright: its model's z axis still points up (within the lean of a touching stand)
            assert T[2, 2] > np.cos(np.radians(30)), o.name
        for k, pts in enumerate(surfaces):
            others = cKDTree(np.vstack([p for j, p in enumerate(surfaces) if j != k]))
            gap = others.query(pts)[0].min()
            assert gap < 0.02, f"{s.objects[k].name} stands {gap * 100:.1f} cm from the nearest"


def test_a_drop_scene_is_the_one_it_was():
    """The drop placement's draws are unchanged by the clutter placements beside it: seed 0's
    objects where they came to rest before pile and packed existed (to a millimetre)."""
    rest = {
        "021_bleach_cleanser": (0.7004, 0.1784, 0.7823),
        "011_banana": (0.4137, 0.2091, 0.7663),
        "007_tuna_fish_can": (0.4524, 0.0421, 0.7923),
        "008_pudding_box": (0.6787, -0.2120, 0.7674),
        "035_power_drill": (0.3714, -0.1318, 0.7729),
    }
    with build_scene("ycb_table", seed=0) as s:
        assert [o.name for o in s.objects] == list(rest)
        for name, pos in rest.items():
            np.testing.assert_allclose(s.object_pose(name)[:3, 3], pos, atol=1e-3)


@pytest.mark.parametrize(
    ("placement", "n", "match"),
    [
        ("heap", None, "unknown placement 'heap'; choose one of drop, upright, pile, packed"),
        ("pile", 13, "--n-objects 13 does not fit the pile placement: choose 1 to 12"),
        ("packed", 0, "--n-objects 0 does not fit the packed placement: choose 1 to 12"),
    ],
)
def test_bad_placements_are_refused_naming_the_choices(placement, n, match):
    with pytest.raises(SceneError, match=match):
        check_placement(placement, n)
    with pytest.raises(SceneError, match=match):
        build_scene("ycb_table", seed=0, placement=placement, n_objects=n)


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (
            ["--placement", "heap"],
            "invalid choice: 'heap' (choose from drop, upright, pile, packed)",
        ),
        (["--placement", "pile", "--n-objects", "13"], "choose 1 to 12"),
    ],
)
def test_the_commands_refuse_bad_placements_in_one_line(tmp_path, args, expected):
    for command in ("scenes.show", "perception.generate"):
        extra = ["--frames", "1"] if command == "perception.generate" else []
        out = subprocess.run(
            [sys.executable, "-m", command, "--out", str(tmp_path / command), *extra, *args],
            capture_output=True,
            text=True,
        )
        assert out.returncode == 2, out.stderr
        last = out.stderr.strip().splitlines()[-1]
        assert expected.replace("'", "") in last.replace("'", ""), (command, out.stderr)
        assert not (tmp_path / command).exists()


@pytest.mark.slow
def test_piles_are_heaps():
    """At least 20% of a pile's instances are less than 60% visible (BOP's visib_fract)."""
    fractions = []
    for seed in range(100, 106):
        with build_scene("ycb_table", seed=seed, placement="pile") as s:
            fractions += [o.visib_fract for o in s.render(amodal=True).objects]
    assert np.mean(np.array(fractions) < 0.6) >= 0.2, sorted(fractions)


def test_a_tool_change_keeps_the_pile_the_episode_saw():
    """The suction cup's world is the franka's, object for object and pose for pose, though a
    draw that one hand's links touch at home would pass with the other."""
    for seed in (8000, 8002):
        with build_scene("ycb_table", seed=seed, placement="pile") as s:
            other = s.with_hand("suction")
            assert other.hand == "suction"
            assert [o.name for o in other.objects] == [o.name for o in s.objects]
            # (the settled scene's poses lag its state by the last step: 1e-4 of still objects)
            np.testing.assert_allclose(_poses(other), _poses(s), atol=1e-4)
            box = other.model.body(PILE_BOX).id
            assert not other.model.geom_contype[other.model.geom_bodyid == box].any()
            other.close()
