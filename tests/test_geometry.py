import numpy as np
import pytest
import trimesh

from scenes.objects import geometry as g
from scenes.objects.texture import Paint

PAINT = Paint(base=(100, 100, 100))


def _volume(part: g.Part) -> float:
    return trimesh.Trimesh(part.vertices, part.faces, process=False).volume


def test_loft_of_a_circle_is_a_closed_outward_cylinder():
    r, h = 0.03, 0.1
    part = g.loft(
        [(0, 0, -h / 2), (r, r, -h / 2), (r, r, h / 2), (0, 0, h / 2)], PAINT, segments=128
    )
    # Positive volume means the faces wind outward; 128 segments lose < 0.1 %.
    assert _volume(part) == pytest.approx(np.pi * r * r * h, rel=1e-3)
    assert part.uv.min() >= 0 and part.uv.max() <= 1


def test_box_has_its_size_and_outward_faces():
    part = g.box((0.02, 0.04, 0.06), PAINT)
    assert np.ptp(part.vertices, axis=0) == pytest.approx([0.02, 0.04, 0.06])
    assert _volume(part) == pytest.approx(0.02 * 0.04 * 0.06)
    # Each face samples its own cell of the 3 x 2 atlas grid.
    cells = {
        (int(u * 3 - 1e-9), int((1 - v) * 2 - 1e-9)) for u, v in part.uv.reshape(6, 4, 2).mean(1)
    }
    assert len(cells) == 6


def test_tube_is_closed_and_split_into_convex_runs():
    path = g.arc_path(0.05, 0, np.pi, 20)
    part = g.tube(path, 0.01, PAINT, pieces=4)
    assert len(part.hulls) == 4
    expected = np.pi * 0.01**2 * np.pi * 0.05  # a half torus
    assert abs(_volume(part)) == pytest.approx(expected, rel=0.05)


def test_revolve_sectors_cover_a_ring_without_filling_it():
    ring = [(0.04, 0.0), (0.045, 0.0), (0.045, 0.05), (0.04, 0.05)]
    pieces = g.revolve_sectors(ring, 12)
    assert len(pieces) == 12
    vol = sum(trimesh.convex.convex_hull(p).volume for p in pieces)
    shell = np.pi * (0.045**2 - 0.04**2) * 0.05
    # Chords across each 30-degree wedge thicken the wall inward by at most 1.4 mm.
    assert vol == pytest.approx(shell, rel=0.15)
    assert vol < 0.3 * trimesh.convex.convex_hull(np.vstack(pieces)).volume
