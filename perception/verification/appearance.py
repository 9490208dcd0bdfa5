"""A model's appearance for verification: surface samples with their normals and texture
colours, from a textured mesh (texture coordinates and an image, or vertex colours)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import trimesh
from scipy.spatial import cKDTree

from perception.errors import PerceptionError
from scenes.profiling import timed


@dataclass(eq=False)
class TexturedModel:
    """Surface samples of one object in its model frame (metres), colours in 0..1."""

    name: str
    points: np.ndarray  # (M, 3)
    normals: np.ndarray  # (M, 3) unit, outward
    colours: np.ndarray  # (M, 3)
    surface: np.ndarray  # (D, 3) a denser sample of the surface, for finding its symmetries
    symmetric: bool = False  # scored with ADD-S in ADD(S)

    @cached_property
    def centroid(self) -> np.ndarray:
        return self.points.mean(axis=0)

    @cached_property
    def tree(self) -> cKDTree:
        return cKDTree(self.points)

    @cached_property
    def detail(self) -> np.ndarray:
        """(M, 3) each sample's colour less the mean colour of the samples within 12 mm: the
        texture's fine print, as `Observation.detail` is the image's (shading and broad bands
        cancel in both)."""
        neighbours = self.tree.query_ball_point(self.points, r=0.012)
        mean = np.array([self.colours[n].mean(axis=0) for n in neighbours])
        return self.colours - mean

    @cached_property
    def textured(self) -> bool:
        """Whether the colours vary at all: a uniform model's orientation shows only in shape."""
        return bool(self.colours.std(axis=0).max() > 0.02)

    @classmethod
    @timed("verification models")
    def from_mesh(
        cls, name: str, mesh: trimesh.Trimesh, count: int = 1500, seed: int = 0, **kw
    ) -> TexturedModel:
        """Area-uniform samples of `mesh` (in metres) with the colour of its texture at each
        sample (bilinear in the image), or of its vertex colours (interpolated)."""
        pts, faces = trimesh.sample.sample_surface(mesh, count, seed=seed)
        pts = np.asarray(pts, dtype=np.float64)
        tri = mesh.vertices[mesh.faces[faces]]
        bary = trimesh.triangles.points_to_barycentric(tri, pts)
        colours = _colours(mesh, faces, bary)
        normals = np.asarray(mesh.face_normals[faces], dtype=np.float64)
        dense, _ = trimesh.sample.sample_surface(mesh, 20 * count, seed=seed + 1)
        return cls(name, pts, normals, colours, np.asarray(dense, np.float64), **kw)


def _colours(mesh: trimesh.Trimesh, faces: np.ndarray, bary: np.ndarray) -> np.ndarray:
    visual = mesh.visual
    if isinstance(visual, trimesh.visual.TextureVisuals) and visual.uv is not None:
        image = getattr(visual.material, "image", None)
        if image is None:
            image = getattr(visual.material, "baseColorTexture", None)
        if image is not None:
            uv = np.einsum("fk,fkj->fj", bary, visual.uv[mesh.faces[faces]])
            return sample_texture(np.asarray(image.convert("RGB")), uv)
    if isinstance(visual, trimesh.visual.ColorVisuals) and visual.kind == "vertex":
        rgb = np.asarray(visual.vertex_colors[:, :3], dtype=np.float64) / 255.0
        return np.einsum("fk,fkj->fj", bary, rgb[mesh.faces[faces]])
    raise PerceptionError(
        "this model has no colour (neither texture coordinates with an image nor vertex "
        "colours): verification compares colours; write the models with their texture "
        "(python -m perception.generate does, as BOP's YCB-V models have)"
    )


def sample_texture(image: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear colours (0..1) of an (H, W, 3) uint8 image at OBJ texture coordinates (v = 0 at
    the image's bottom), wrapping as the renderer does."""
    h, w = image.shape[:2]
    x = np.mod(uv[:, 0], 1.0) * w - 0.5
    y = (1.0 - np.mod(uv[:, 1], 1.0)) * h - 0.5
    x0, y0 = np.floor(x).astype(int), np.floor(y).astype(int)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    img = image.astype(np.float64) / 255.0

    def at(yy: np.ndarray, xx: np.ndarray) -> np.ndarray:
        return img[np.clip(yy, 0, h - 1), np.mod(xx, w)]

    top = at(y0, x0) * (1 - fx) + at(y0, x0 + 1) * fx
    bottom = at(y0 + 1, x0) * (1 - fx) + at(y0 + 1, x0 + 1) * fx
    return top * (1 - fy) + bottom * fy
