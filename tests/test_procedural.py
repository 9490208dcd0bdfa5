import numpy as np
import pytest
import trimesh

from scenes.objects.procedural import build_object
from scenes.objects.registry import YCB_VIDEO_OBJECTS

NAMES = [o.name for o in YCB_VIDEO_OBJECTS]
# Sizes are published without handles and with the banana's bend unspecified:
# those axes are compared only where the size fixes them.
FREE_AXES = {"019_pitcher_base": [0], "025_mug": [0], "011_banana": [0]}
TOLERANCE_MM = {"011_banana": 6.0, "037_scissors": 1.5}


@pytest.fixture(scope="module", params=NAMES)
def model(request):
    return build_object(request.param)


def test_size_matches_the_published_size(model):
    extents_mm = model.extents * 1000
    tol = TOLERANCE_MM.get(model.name, 1.0)
    for axis in range(3):
        if axis in FREE_AXES.get(model.name, []):
            assert extents_mm[axis] >= model.info.size_mm[axis] - tol
        else:
            assert extents_mm[axis] == pytest.approx(model.info.size_mm[axis], abs=tol), axis


def test_centred_on_its_bounding_box(model):
    centre = (model.vertices.min(0) + model.vertices.max(0)) / 2
    assert np.abs(centre).max() < 1e-9


def test_mass_and_inertia_are_physical(model):
    mp = model.mass_properties
    assert mp.mass == pytest.approx(model.info.mass_kg)
    evals = np.linalg.eigvalsh(mp.inertia)
    assert evals.min() > 0
    assert evals.max() <= evals.sum() - evals.max() + 1e-12  # triangle inequality of inertia


def test_model_points_lie_on_the_visual_surface(model):
    mesh = trimesh.Trimesh(model.vertices, model.faces, process=False)
    _, dist, _ = trimesh.proximity.closest_point_naive(mesh, model.points[::10])
    assert dist.max() < 1e-6
    assert len(model.points) == 2620


def test_same_inputs_same_meshes():
    a, b = build_object("025_mug"), build_object("025_mug")
    for field in ("vertices", "faces", "uv", "texture", "points"):
        assert np.array_equal(getattr(a, field), getattr(b, field)), field
    assert all(np.array_equal(x, y) for x, y in zip(a.collision, b.collision, strict=True))


@pytest.mark.parametrize(
    "name", ["025_mug", "024_bowl", "051_large_clamp", "019_pitcher_base", "037_scissors"]
)
def test_concave_objects_are_not_their_convex_hull(name):
    model = build_object(name)
    assert len(model.collision) > 3
    parts = sum(trimesh.convex.convex_hull(c).volume for c in model.collision)
    whole = trimesh.convex.convex_hull(np.vstack(model.collision)).volume
    assert parts < 0.6 * whole


def test_mug_opening_is_free_of_collision_geometry():
    """A point inside the mug's cup, above the floor, lies in no collision part."""
    model = build_object("025_mug")
    zmin = model.vertices[:, 2].min()
    cup_axis_x = model.vertices[:, 0].min() + 0.04  # body radius 40 mm from its far side
    probe = np.array([[cup_axis_x, 0.0, zmin + 0.04]])
    for part in model.collision:
        hull = trimesh.convex.convex_hull(part)
        # Inside a convex hull means behind every face plane.
        offsets = np.einsum("ij,ij->i", hull.face_normals, hull.triangles[:, 0])
        assert not np.all(hull.face_normals @ probe[0] - offsets <= 0)


def test_non_symmetric_textures_carry_print_and_symmetric_ones_may_not():
    for info in YCB_VIDEO_OBJECTS:
        tex = build_object(info.name).texture.astype(float)
        spread = tex.reshape(-1, 3).std(axis=0).mean()
        if not info.symmetric:
            assert spread > 15, info.name
