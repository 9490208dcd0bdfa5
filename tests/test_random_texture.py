"""Random appearances: deterministic in their seed, of the texture's shape, and in a scene they
change what the objects look like and nothing else."""

from __future__ import annotations

import numpy as np
import pytest

from scenes import Randomization, build_scene
from scenes.objects.object_set import embedded_model
from scenes.objects.random_texture import KINDS, random_texture


def test_a_random_texture_is_the_originals_shape_and_the_same_for_the_same_seed():
    original = embedded_model("003_cracker_box").texture
    for seed in range(12):  # all three kinds are drawn among twelve seeds
        a = random_texture(np.random.default_rng(seed), original)
        b = random_texture(np.random.default_rng(seed), original)
        assert a.shape == original.shape and a.dtype == np.uint8
        assert np.array_equal(a, b)
        assert np.abs(a.astype(int) - original).mean() > 10
    kinds = {KINDS[int(np.random.default_rng(s).integers(len(KINDS)))] for s in range(12)}
    assert kinds == set(KINDS)


def test_random_appearances_change_the_objects_colours_not_their_depth():
    plain = Randomization()
    with build_scene("ycb_table", seed=3, randomization=plain) as scene:
        before = scene.render()
    with build_scene("ycb_table", seed=3, randomization=Randomization(textures=1.0)) as scene:
        after = scene.render()
    assert np.array_equal(before.depth, after.depth)  # the same objects where they were
    objects = np.any([o.mask_visible for o in before.objects], axis=0)
    change = np.abs(before.rgb.astype(int) - after.rgb).mean(axis=2)
    assert change[objects].mean() > 20
    assert change[~objects].mean() < 1  # table, robot and floor as they were


def test_the_chance_of_a_random_texture_is_a_probability():
    with pytest.raises(ValueError, match="textures"):
        Randomization(textures=1.5)
