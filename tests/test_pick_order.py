"""Which object goes next, from what the camera sees."""

import numpy as np

from grasp_demo.planning.pick_order import (
    Candidate,
    PickOrderConfig,
    burdened,
    on_the_table,
    points_over,
    rank,
)


def _slab(x: float, y: float, z: float, size: float = 0.06, n: int = 400) -> np.ndarray:
    """A flat square of points at height z, centred at (x, y)."""
    rng = np.random.default_rng(0)
    xy = rng.uniform(-size / 2, size / 2, (n, 2)) + [x, y]
    return np.column_stack([xy, np.full(n, z)])


def test_an_object_with_another_lying_on_it_is_burdened():
    under = _slab(0.5, 0.0, 0.80)
    assert burdened(under, _slab(0.5, 0.0, 0.85, size=0.03))
    assert not burdened(under, _slab(0.7, 0.0, 0.85))  # beside it, not on it
    assert not burdened(under, _slab(0.5, 0.0, 0.795))  # level with it: a neighbour's edge
    assert not burdened(under, np.zeros((0, 3)))


def test_points_over_counts_as_its_formula_by_brute_force():
    rng = np.random.default_rng(3)
    cfg = PickOrderConfig()
    surface = np.column_stack([rng.uniform(0.4, 0.5, (300, 2)), rng.uniform(0.80, 0.84, 300)])
    others = np.column_stack([rng.uniform(0.38, 0.52, (2000, 2)), rng.uniform(0.78, 0.88, 2000)])
    d = np.linalg.norm(others[:, None, :2] - surface[None, :, :2], axis=2)
    near = d <= cfg.footprint
    highest = np.where(near, surface[None, :, 2], -np.inf).max(axis=1)
    expected = int(np.count_nonzero(near.any(axis=1) & (others[:, 2] > highest + cfg.clearance)))
    assert 0 < expected < len(others)
    assert points_over(surface, others, cfg) == expected


def test_free_objects_go_first_then_confident_ones_then_the_highest():
    surfaces = {
        "bottom": _slab(0.5, 0.0, 0.80),
        "on_top": _slab(0.5, 0.0, 0.86, size=0.03),
        "tall_unsure": _slab(0.3, 0.2, 0.95),
        "low_sure": _slab(0.3, -0.2, 0.78),
        "high_sure": _slab(0.7, -0.2, 0.90),
    }
    confident = {"tall_unsure": False, "low_sure": True, "high_sure": True, "bottom": True}
    order = [c.name for c in rank(surfaces, surfaces, confident)]
    assert order == ["high_sure", "on_top", "low_sure", "tall_unsure", "bottom"]


def test_an_object_another_lies_wholly_on_carries_it_and_one_leaned_on_does_not():
    surfaces = {
        "bowl": _slab(0.5, 0.0, 0.80, size=0.12),
        "box_in_it": _slab(0.5, 0.0, 0.84, size=0.04),  # all of it over the bowl
        "leaning": _slab(0.59, 0.0, 0.83, size=0.06),  # its edge over the bowl's
    }
    ranked = {c.name: c for c in rank(surfaces, surfaces, {})}
    assert ranked["bowl"].burdened and ranked["bowl"].carries
    assert not ranked["box_in_it"].carries and not ranked["leaning"].carries
    # the leaning one alone burdens the bowl but is not carried by it
    alone = {k: surfaces[k] for k in ("bowl", "leaning")}
    bowl = next(c for c in rank(alone, alone, {}) if c.name == "bowl")
    assert bowl.burdened and not bowl.carries


def test_the_order_key_reads_as_its_rule():
    free = Candidate("a", top=0.8, burdened=False, confident=None)
    assert free.key() < Candidate("b", top=0.9, burdened=True, confident=True).key()
    assert free.key() < Candidate("c", top=0.9, burdened=False, confident=False).key()
    assert Candidate("d", top=0.9, burdened=False, confident=None).key() < free.key()


def test_a_detection_on_the_floor_is_not_on_the_table():
    table = (0.75, (-0.2, 1.0), (-0.6, 0.6))
    assert on_the_table(_slab(0.5, 0.0, 0.78), *table)
    assert not on_the_table(_slab(0.25, -0.7, 0.03), *table)  # beside the table, on the floor
    assert not on_the_table(_slab(0.5, 0.0, 0.5), *table)  # under the top
    assert not on_the_table(np.zeros((0, 3)), *table)
