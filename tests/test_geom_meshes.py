"""Triangle meshes of MJCF geoms agree with MuJoCo's own bounding boxes of those geoms."""

import mujoco
import numpy as np
import pytest

from scenes import build_scene
from scenes.geom_meshes import body_meshes, geom_mesh
from scenes.robot import names


def _check_against_aabb(model, data, geom: int) -> None:
    mesh = geom_mesh(model, geom)
    bid = model.geom_bodyid[geom]
    world = mesh.vertices @ data.xmat[bid].reshape(3, 3).T + data.xpos[bid]
    # back into the geom's own frame, where MuJoCo keeps its bounding box (centre, half sizes)
    local = (world - data.geom_xpos[geom]) @ data.geom_xmat[geom].reshape(3, 3)
    centre, half = model.geom_aabb[geom, :3], model.geom_aabb[geom, 3:]
    assert (np.abs(local - centre) <= half + 1e-6).all()
    np.testing.assert_allclose(np.abs(local - centre).max(axis=0), half, rtol=0.06)


def test_the_robots_visual_geoms_fill_mujocos_bounding_boxes(robot):
    scene = build_scene("ycb_table", seed=0, robot=robot)
    m, d = scene.model, scene.data
    bodies = names.LINKS + (names.HAND,) + names.FINGERS
    geoms = [g.id for b in bodies for g in body_meshes(m, b)]
    assert len(geoms) >= len(bodies)
    assert all(m.geom_group[g] == 2 for g in geoms)  # visual geoms only
    for g in geoms:
        _check_against_aabb(m, d, g)


def test_the_table_and_floor_come_in_their_colours():
    scene = build_scene("ycb_table", seed=0)
    m, d = scene.model, scene.data
    top = next(g for g in body_meshes(m, "table") if g.geom == "table_top")
    _check_against_aabb(m, d, m.geom("table_top").id)
    assert not np.allclose(top.rgba[:3], 1.0)  # the texture's mean colour, not the white tint
    (floor,) = body_meshes(m, "world")
    assert np.ptp(floor.vertices[:, 2]) == 0 and len(floor.faces) == 2


@pytest.mark.parametrize("kind", ["sphere", "capsule", "cylinder", "ellipsoid"])
def test_primitives(kind):
    spec = mujoco.MjSpec()
    body = spec.worldbody.add_body(pos=[0.1, 0.2, 0.3])
    body.add_geom(type=getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}"), size=[0.05, 0.08, 0.03])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    _check_against_aabb(model, data, 0)
