"""Adds an `ObjectModel` to a MuJoCo spec: a free body, a textured visual, convex collision geoms.

MuJoCo re-centres every mesh on its centroid and principal axes when it
compiles, and moves the geom by the inverse offset (`mesh_pos`, `mesh_quat`).
Geoms are attached at the body origin, so the compiled mesh still sits where
the model file put it and the body frame *is* the model frame: the free
joint's pose is the object's pose. `tests/test_ycb_table.py` checks this
against rendered depth.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from scenes.objects.model import ObjectModel

VISUAL_GROUP = 2  # rendered by default
COLLISION_GROUP = 3  # hidden by default, like the Menagerie's collision class


@dataclass(frozen=True)
class ObjectNames:
    """Stable MuJoCo names of one object's elements."""

    body: str
    joint: str
    visual_geom: str
    collision_prefix: str

    @classmethod
    def of(cls, object_name: str) -> ObjectNames:
        return cls(
            body=object_name,
            joint=f"{object_name}_joint",
            visual_geom=f"{object_name}_visual",
            collision_prefix=f"{object_name}_collision_",
        )


def add_object(
    spec: mujoco.MjSpec,
    model: ObjectModel,
    pos: np.ndarray,
    quat: np.ndarray,
    friction: tuple[float, float, float] = (1.0, 0.005, 1e-4),
) -> ObjectNames:
    names = ObjectNames.of(model.name)
    h, w = model.texture.shape[:2]
    tex = spec.add_texture(
        name=f"{model.name}_texture",
        type=mujoco.mjtTexture.mjTEXTURE_2D,
        width=w,
        height=h,
        nchannel=3,
    )
    # MuJoCo's texture row 0 is v = 0; our images, like OBJ's, have v = 0 at the bottom.
    tex.data = np.ascontiguousarray(np.flipud(model.texture)).tobytes()
    mat = spec.add_material(name=f"{model.name}_material", specular=0.2, shininess=0.3)
    mat.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = tex.name

    visual = spec.add_mesh(
        name=f"{model.name}_visual",
        uservert=model.vertices.ravel().tolist(),
        userface=model.faces.ravel().tolist(),
        usertexcoord=model.uv.ravel().tolist(),
    )
    # The visual surface need not be closed; "shell" inertia never rejects it.
    visual.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL

    body = spec.worldbody.add_body(name=names.body, pos=list(pos), quat=list(quat))
    body.add_freejoint(name=names.joint)
    mp = model.mass_properties
    body.explicitinertial = True
    body.mass = mp.mass
    body.ipos = mp.com.tolist()
    evals, evecs = np.linalg.eigh(mp.inertia)
    if np.linalg.det(evecs) < 0:
        evecs[:, 0] *= -1
    quat_i = np.empty(4)
    mujoco.mju_mat2Quat(quat_i, evecs.ravel())
    body.iquat = quat_i.tolist()
    body.inertia = np.maximum(evals, 1e-9).tolist()

    body.add_geom(
        name=names.visual_geom,
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=visual.name,
        material=mat.name,
        contype=0,
        conaffinity=0,
        group=VISUAL_GROUP,
    )
    for k, points in enumerate(model.collision):
        mesh = spec.add_mesh(name=f"{names.collision_prefix}{k}", uservert=points.ravel().tolist())
        body.add_geom(
            name=f"{names.collision_prefix}{k}",
            type=mujoco.mjtGeom.mjGEOM_MESH,
            meshname=mesh.name,
            group=COLLISION_GROUP,
            friction=list(friction),
            rgba=[0.5, 0.5, 0.5, 1],
        )
    return names
