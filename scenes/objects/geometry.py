"""Textured mesh primitives for the procedural objects: lofts, boxes, tubes, hulls.

Each primitive returns a `Part`: a triangle mesh with per-vertex UVs in its own
unit square (the texture atlas places that square later), the paint for its
texture, and the convex point sets that make up its collision model.
UVs follow the OBJ convention: v = 0 is the bottom row of the image.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import trimesh

from scenes.objects.texture import Paint

Section = Callable[[np.ndarray], np.ndarray]  # t in [0, 1) -> (len(t), 2) unit curve


@dataclass
class Part:
    vertices: np.ndarray  # (N, 3) float64, metres, object frame
    faces: np.ndarray  # (F, 3) int64, counter-clockwise seen from outside
    uv: np.ndarray  # (N, 2) in the part's unit square
    paint: Paint
    hulls: list[np.ndarray] = field(default_factory=list)  # convex collision pieces

    def transformed(self, matrix: np.ndarray) -> Part:
        """The part moved by a 4x4 rigid transform."""
        R, t = matrix[:3, :3], matrix[:3, 3]
        return Part(
            vertices=self.vertices @ R.T + t,
            faces=self.faces,
            uv=self.uv,
            paint=self.paint,
            hulls=[h @ R.T + t for h in self.hulls],
        )


def circle(t: np.ndarray) -> np.ndarray:
    a = 2 * np.pi * t
    return np.stack([np.cos(a), np.sin(a)], axis=1)


def superellipse(power: float) -> Section:
    """A rounded rectangle: |x|^p + |y|^p = 1 (p = 2 is a circle)."""

    def section(t: np.ndarray) -> np.ndarray:
        c = circle(t)
        return np.sign(c) * np.abs(c) ** (2.0 / power)

    return section


def _grid_faces(rows: int, cols: int) -> np.ndarray:
    """Two triangles per quad of a (rows x cols) vertex grid, row-major."""
    r, c = np.meshgrid(np.arange(rows - 1), np.arange(cols - 1), indexing="ij")
    a = (r * cols + c).ravel()
    b, d = a + 1, a + cols
    e = d + 1
    return np.concatenate([np.stack([a, b, e], 1), np.stack([a, e, d], 1)])


def _drop_degenerate(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    tri = vertices[faces]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    return faces[area > 1e-12]


def loft(
    profile: list[tuple[float, float, float]],
    paint: Paint,
    section: Section = circle,
    segments: int = 48,
    convex: bool = True,
) -> Part:
    """A solid swept along z: each profile row (scale_x, scale_y, z) scales `section`.

    Rows with zero scale close the solid at that end. The UV wraps u around the
    section and runs v along the profile's arc length, so a label printed on
    the texture sits on the side and breaks the solid's rotational symmetry.
    """
    prof = np.asarray(profile, dtype=float)
    t = np.linspace(0.0, 1.0, segments + 1)
    sec = section(t[:-1])
    sec = np.vstack([sec, sec[:1]])  # duplicated seam column carries u = 1
    rows = len(prof)
    verts = np.empty((rows, segments + 1, 3))
    verts[..., 0] = prof[:, None, 0] * sec[None, :, 0]
    verts[..., 1] = prof[:, None, 1] * sec[None, :, 1]
    verts[..., 2] = prof[:, None, 2]
    verts = verts.reshape(-1, 3)
    # Arc length of the profile in the x-z plane gives an undistorted v.
    step = np.hypot(np.diff(prof[:, 0]), np.diff(prof[:, 2]))
    arc = np.concatenate([[0.0], np.cumsum(step)])
    v = arc / max(arc[-1], 1e-12)
    uv = np.stack(np.meshgrid(v, t, indexing="ij")[::-1], axis=-1).reshape(-1, 2)
    faces = _drop_degenerate(verts, _grid_faces(rows, segments + 1))
    hulls = [verts] if convex else []
    return Part(verts, faces, uv, paint, hulls)


def revolve_sectors(
    profile: list[tuple[float, float]], sectors: int, samples: int = 3
) -> list[np.ndarray]:
    """Convex pieces of a solid of revolution whose (r, z) cross-section is convex.

    The cross-section polygon is swept through `sectors` equal wedges; each wedge
    is convex when the polygon is, so a hollow shell (a bowl wall, a mug wall)
    becomes a ring of convex pieces instead of one hull that would fill it.
    """
    rz = np.asarray(profile, dtype=float)
    pieces = []
    for k in range(sectors):
        a = np.linspace(2 * np.pi * k / sectors, 2 * np.pi * (k + 1) / sectors, samples)
        pts = np.stack(
            [
                rz[None, :, 0] * np.cos(a)[:, None],
                rz[None, :, 0] * np.sin(a)[:, None],
                np.broadcast_to(rz[None, :, 1], (samples, len(rz))),
            ],
            axis=-1,
        ).reshape(-1, 3)
        pieces.append(pts)
    return pieces


_BOX_FACES = (  # (normal axis, sign, u axis, v axis) per face, in atlas order
    (0, +1, 1, 2),
    (0, -1, 1, 2),
    (1, +1, 0, 2),
    (1, -1, 0, 2),
    (2, +1, 0, 1),
    (2, -1, 0, 1),
)


def box(size: tuple[float, float, float], paint: Paint) -> Part:
    """A box centred at the origin; face k of `_BOX_FACES` maps to atlas cell k of a 3x2 grid."""
    half = np.asarray(size, dtype=float) / 2
    verts, uvs, faces = [], [], []
    for k, (n, s, ua, va) in enumerate(_BOX_FACES):
        corners = []
        for cu, cv in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
            p = np.zeros(3)
            p[n] = s * half[n]
            p[ua] = cu * half[ua] * (s if n != 1 else -s)  # u runs left to right seen from outside
            p[va] = cv * half[va]
            corners.append(p)
            col, row = k % 3, k // 3
            uvs.append(((col + (cu + 1) / 2) / 3, 1 - (row + 1 - (cv + 1) / 2) / 2))
        base = 4 * k
        verts.extend(corners)
        faces.extend([(base, base + 1, base + 2), (base, base + 2, base + 3)])
    v = np.asarray(verts)
    f = _orient_outward(v, np.asarray(faces, dtype=np.int64))
    return Part(v, f, np.asarray(uvs), paint, [v.copy()])


def _orient_outward(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Flip faces of a star-shaped part whose normals point towards its centroid."""
    centre = vertices.mean(axis=0)
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    inward = np.einsum("ij,ij->i", normal, tri.mean(axis=1) - centre) < 0
    faces = faces.copy()
    faces[inward] = faces[inward][:, ::-1]
    return faces


def _frames(path: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Parallel-transport normal and binormal along a polyline."""
    tangent = np.gradient(path, axis=0)
    tangent /= np.linalg.norm(tangent, axis=1, keepdims=True)
    ref = np.array([0.0, 0.0, 1.0]) if abs(tangent[0, 2]) < 0.9 else np.array([1.0, 0.0, 0.0])
    normal = np.cross(ref, tangent[0])
    normals = []
    for tan in tangent:
        normal = normal - tan * (normal @ tan)
        normal /= np.linalg.norm(normal)
        normals.append(normal)
    normals = np.asarray(normals)
    return normals, np.cross(tangent, normals)


def tube(
    path: np.ndarray,
    radius: np.ndarray | float,
    paint: Paint,
    segments: int = 16,
    pieces: int = 1,
    scale: tuple[float, float] = (1.0, 1.0),
) -> Part:
    """A closed tube swept along `path` (K, 3); its collision model is `pieces` convex runs.

    `scale` flattens the cross-section (normal, binormal), for blades and handles.
    """
    path = np.asarray(path, dtype=float)
    k = len(path)
    r = np.broadcast_to(np.asarray(radius, dtype=float), (k,))
    normals, binormals = _frames(path)
    t = np.linspace(0.0, 1.0, segments + 1)
    sec = circle(t)
    sec[-1] = sec[0]
    ring = (
        path[:, None, :]
        + r[:, None, None] * scale[0] * sec[None, :, 0, None] * normals[:, None, :]
        + r[:, None, None] * scale[1] * sec[None, :, 1, None] * binormals[:, None, :]
    )
    verts = ring.reshape(-1, 3)
    arc = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
    v = arc / max(arc[-1], 1e-12)
    uv = np.stack(np.meshgrid(v, t, indexing="ij")[::-1], axis=-1).reshape(-1, 2)
    faces = [_grid_faces(k, segments + 1)]
    # End caps: a centre vertex joined to each ring edge.
    caps_v, caps_uv = [], []
    for end, row in ((0, 0), (1, k - 1)):
        centre_index = len(verts) + len(caps_v)
        caps_v.append(path[row])
        caps_uv.append((0.5, v[row]))
        ring_start = row * (segments + 1)
        idx = np.arange(segments)
        a, b = ring_start + idx, ring_start + idx + 1
        c = np.full(segments, centre_index)
        faces.append(np.stack([a, c, b] if end == 0 else [a, b, c], axis=1))
    verts = np.vstack([verts, np.asarray(caps_v)])
    uv = np.vstack([uv, np.asarray(caps_uv)])
    faces = _drop_degenerate(verts, np.concatenate(faces).astype(np.int64))
    bounds = np.linspace(0, k - 1, pieces + 1).round().astype(int)
    hulls = [ring[bounds[i] : bounds[i + 1] + 1].reshape(-1, 3) for i in range(pieces)]
    return Part(verts, faces, uv, paint, hulls)


def hull(points: np.ndarray, paint: Paint) -> Part:
    """The convex hull of `points`, textured by projection onto its two largest extents."""
    mesh = trimesh.convex.convex_hull(np.asarray(points, dtype=float))
    # Unshare vertices so each face samples its own projection without stretching.
    verts = mesh.vertices[mesh.faces].reshape(-1, 3)
    faces = np.arange(len(verts)).reshape(-1, 3)
    lo, hi = verts.min(axis=0), verts.max(axis=0)
    axes = np.argsort(hi - lo)[::-1][:2]
    uv = (verts[:, axes] - lo[axes]) / np.maximum(hi[axes] - lo[axes], 1e-12)
    return Part(verts, faces, uv, paint, [np.asarray(mesh.vertices)])


def arc_path(radius: float, start: float, stop: float, samples: int) -> np.ndarray:
    """Points on a circle of `radius` in the x-y plane, angles in radians."""
    a = np.linspace(start, stop, samples)
    return np.stack([radius * np.cos(a), radius * np.sin(a), np.zeros_like(a)], axis=1)


def rigid(rotation: np.ndarray | None = None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    m = np.eye(4)
    if rotation is not None:
        m[:3, :3] = rotation
    m[:3, 3] = translation
    return m
