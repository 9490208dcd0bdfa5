"""One object's model: textured visual mesh, convex collision parts, mass and model points.

The object's pose always refers to the frame of this model (the frame of its
`textured.obj`), never to the centred frame MuJoCo compiles a mesh into.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import trimesh

from scenes.objects.registry import ObjectInfo


@dataclass(frozen=True)
class MassProperties:
    mass: float  # kg
    com: np.ndarray  # (3,) object frame, metres
    inertia: np.ndarray  # (3, 3) about the centre of mass, kg m^2


@dataclass(eq=False)
class ObjectModel:
    info: ObjectInfo
    vertices: np.ndarray  # (N, 3) metres
    faces: np.ndarray  # (F, 3)
    uv: np.ndarray  # (N, 2), OBJ convention (v = 0 at the image bottom)
    texture: np.ndarray  # (H, W, 3) uint8
    collision: list[np.ndarray]  # convex point sets; each one's hull is one collision geom
    points: np.ndarray  # (M, 3) model points for pose metrics

    def __post_init__(self) -> None:
        # Models are shared (cached, used by many scenes): their arrays are read-only.
        for name in ("vertices", "faces", "uv", "texture", "points"):
            array = np.ascontiguousarray(getattr(self, name))
            array.setflags(write=False)
            setattr(self, name, array)
        for part in self.collision:
            part.setflags(write=False)

    @property
    def name(self) -> str:
        return self.info.name

    @cached_property
    def diameter(self) -> float:
        """Largest distance between two model points (BOP's object diameter)."""
        hull_pts = trimesh.convex.convex_hull(self.points).vertices
        d = np.linalg.norm(hull_pts[:, None] - hull_pts[None], axis=-1)
        return float(d.max())

    @cached_property
    def extents(self) -> np.ndarray:
        return self.vertices.max(axis=0) - self.vertices.min(axis=0)

    def trimesh(self) -> trimesh.Trimesh:
        """The visual mesh with its texture, for export and sampling."""
        from PIL import Image

        visual = trimesh.visual.TextureVisuals(
            uv=self.uv,
            material=trimesh.visual.material.SimpleMaterial(image=Image.fromarray(self.texture)),
        )
        return trimesh.Trimesh(self.vertices, self.faces, visual=visual, process=False)

    @cached_property
    def mass_properties(self) -> MassProperties:
        """Published mass spread uniformly over the collision parts' volume."""
        hulls = [trimesh.convex.convex_hull(c) for c in self.collision]
        vols = np.array([h.volume for h in hulls])
        if vols.sum() <= 0:
            raise ValueError(f"{self.name}: collision parts enclose no volume")
        coms = np.array([h.center_mass for h in hulls])
        com = (vols[:, None] * coms).sum(axis=0) / vols.sum()
        density = self.info.mass_kg / vols.sum()
        inertia = np.zeros((3, 3))
        for h, v, c in zip(hulls, vols, coms, strict=True):
            # trimesh's moment_inertia is about the hull's own centre of mass, at unit density.
            d = c - com
            inertia += density * h.moment_inertia + density * v * (
                d @ d * np.eye(3) - np.outer(d, d)
            )
        return MassProperties(mass=self.info.mass_kg, com=com, inertia=inertia)


def sample_surface_points(
    vertices: np.ndarray, faces: np.ndarray, count: int = 2620, seed: int = 0
) -> np.ndarray:
    """Area-uniform surface sample, as YCB-Video's points.xyz (2620 points)."""
    mesh = trimesh.Trimesh(vertices, faces, process=False)
    pts, _ = trimesh.sample.sample_surface(mesh, count, seed=seed)
    return np.asarray(pts, dtype=np.float64)
