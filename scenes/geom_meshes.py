"""Triangle meshes of a compiled MuJoCo model's geoms, in their bodies' frames and colours: what
a viewer outside MuJoCo needs to draw the robot, the table and the floor as MuJoCo does."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import trimesh

VISUAL_GROUP = 2  # Menagerie's and this project's convention: group 2 is seen, group 3 collides
PLANE_HALF_SIZE = 5.0  # an infinite plane (size 0) is drawn this large, metres
_DEFAULT_RGBA = np.array([0.5, 0.5, 0.5, 1.0])


@dataclass(frozen=True)
class GeomMesh:
    id: int  # the geom's id in the compiled model
    geom: str  # the geom's name ("geom<id>" when it has none)
    body: str  # the body's name ("body<id>" when it has none)
    vertices: np.ndarray  # (N, 3) in the body's frame, metres
    faces: np.ndarray  # (F, 3) int32
    rgba: np.ndarray  # (4,) in [0, 1]


def _primitive(kind: int, size: np.ndarray) -> trimesh.Trimesh | None:
    g = mujoco.mjtGeom
    if kind == g.mjGEOM_BOX:
        return trimesh.creation.box(extents=2 * size)
    if kind == g.mjGEOM_SPHERE:
        return trimesh.creation.icosphere(subdivisions=2, radius=size[0])
    if kind == g.mjGEOM_ELLIPSOID:
        mesh = trimesh.creation.icosphere(subdivisions=2, radius=1.0)
        mesh.vertices *= size
        return mesh
    if kind == g.mjGEOM_CYLINDER:
        return trimesh.creation.cylinder(radius=size[0], height=2 * size[1], sections=24)
    if kind == g.mjGEOM_CAPSULE:
        return trimesh.creation.capsule(height=2 * size[1], radius=size[0], count=[12, 12])
    if kind == g.mjGEOM_PLANE:
        hx, hy = (s if s > 0 else PLANE_HALF_SIZE for s in size[:2])
        vertices = np.array([[-hx, -hy, 0], [hx, -hy, 0], [hx, hy, 0], [-hx, hy, 0]], float)
        return trimesh.Trimesh(vertices, [[0, 1, 2], [0, 2, 3]], process=False)
    return None  # heightfields and signed-distance geoms are not drawn


def _texture_mean(model: mujoco.MjModel, tex: int) -> np.ndarray:
    n = model.tex_width[tex] * model.tex_height[tex] * model.tex_nchannel[tex]
    data = model.tex_data[model.tex_adr[tex] : model.tex_adr[tex] + n]
    texels = data.reshape(-1, model.tex_nchannel[tex])[:, :3]
    return texels.mean(axis=0) / 255.0


def _rgba(model: mujoco.MjModel, geom: int) -> np.ndarray:
    """MuJoCo's own rule: a material's colour wins unless the geom's rgba was set; a material's
    texture is drawn as its mean colour (the recording shows textured objects from their own
    models, and a table's or floor's mean colour is what a reader needs of it)."""
    rgba = model.geom_rgba[geom].copy()
    mat = model.geom_matid[geom]
    if mat >= 0 and np.allclose(rgba, _DEFAULT_RGBA):
        rgba = model.mat_rgba[mat].copy()
        tex = model.mat_texid[mat, mujoco.mjtTextureRole.mjTEXROLE_RGB]
        if tex >= 0:
            rgba[:3] *= _texture_mean(model, tex)
    return rgba


def geom_mesh(model: mujoco.MjModel, geom: int) -> GeomMesh | None:
    """Geom `geom` as a triangle mesh in its body's frame (None for kinds not drawn)."""
    kind = int(model.geom_type[geom])
    if kind == mujoco.mjtGeom.mjGEOM_MESH:
        mid = model.geom_dataid[geom]
        v0, nv = model.mesh_vertadr[mid], model.mesh_vertnum[mid]
        f0, nf = model.mesh_faceadr[mid], model.mesh_facenum[mid]
        vertices, faces = model.mesh_vert[v0 : v0 + nv].astype(float), model.mesh_face[f0 : f0 + nf]
    else:
        prim = _primitive(kind, model.geom_size[geom])
        if prim is None:
            return None
        vertices, faces = np.asarray(prim.vertices, float), np.asarray(prim.faces)
    # The compiler puts a mesh's vertices in its geom's frame; the geom sits in its body's.
    rot = np.empty(9)
    mujoco.mju_quat2Mat(rot, model.geom_quat[geom])
    vertices = vertices @ rot.reshape(3, 3).T + model.geom_pos[geom]
    bid = int(model.geom_bodyid[geom])
    body = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, bid) or f"body{bid}"
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom) or f"geom{geom}"
    return GeomMesh(geom, name, body, vertices, faces.astype(np.int32), _rgba(model, geom))


def body_meshes(model: mujoco.MjModel, body: str) -> list[GeomMesh]:
    """The visual geoms (group 2) of `body` as meshes, or all its geoms when it has none in that
    group (a table or floor modelled with one geom that both shows and collides); geoms that
    MuJoCo would draw fully transparent are left out."""
    bid = model.body(body).id
    geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == bid]
    visual = [g for g in geoms if model.geom_group[g] == VISUAL_GROUP]
    meshes = [geom_mesh(model, g) for g in (visual or geoms) if _rgba(model, g)[3] > 0]
    return [m for m in meshes if m is not None]
