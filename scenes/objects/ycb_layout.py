"""Reads and writes object models in the YCB-Video layout.

    DIR/models/<name>/textured.obj   (+ textured.mtl)   visual mesh with UVs
    DIR/models/<name>/texture_map.png                   its texture
    DIR/models/<name>/points.xyz                        model points, metres, one "x y z" a line
    DIR/models/<name>/collision.npz                     optional: convex parts (ours)
    DIR/models/objects.json                             optional: ids, masses, symmetry

A folder of real YCB-Video models (no collision.npz, no objects.json) reads
as is: the 21 names are in the registry, and collision parts come from a
convex decomposition (V-HACD) cached outside the user's folder.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import trimesh
from PIL import Image

from scenes.disk_cache import cache_root, content_key, memoised
from scenes.errors import SceneError
from scenes.objects.model import ObjectModel, sample_surface_points
from scenes.objects.registry import ObjectInfo, get_object

REQUIRED_FILES = ("textured.obj", "texture_map.png")
OBJECTS_JSON = "objects.json"


def models_root(path: Path) -> Path:
    """Accept either DIR or DIR/models."""
    path = Path(path)
    if not path.is_dir():
        raise SceneError(f"models folder {path} does not exist")
    return path / "models" if (path / "models").is_dir() else path


def list_models(path: Path) -> list[str]:
    root = models_root(path)
    names = sorted(p.name for p in root.iterdir() if (p / "textured.obj").exists())
    if not names:
        raise SceneError(
            f"no models in {root}: expected <name>/textured.obj folders (the YCB-Video layout)"
        )
    return names


def read_infos(path: Path) -> list[ObjectInfo]:
    """Object facts from objects.json, else from the registry by YCB-Video name."""
    root = models_root(path)
    names = list_models(root)
    meta_path = root / OBJECTS_JSON
    if meta_path.exists():
        meta = {m["name"]: m for m in json.loads(meta_path.read_text())}
        missing = [n for n in names if n not in meta]
        if missing:
            raise SceneError(
                f"{meta_path} does not describe {', '.join(missing)}; add an entry each"
            )
        infos = []
        for n in names:
            m = meta[n]
            infos.append(
                ObjectInfo(
                    id=int(m["id"]),
                    name=n,
                    shape=m.get("shape", "mesh"),
                    size_mm=tuple(m.get("size_mm", (0, 0, 0))),
                    mass_g=float(m["mass_g"]),
                    symmetric=bool(m.get("symmetric", False)),
                )
            )
        return infos
    infos = []
    for n in names:
        try:
            infos.append(get_object(n))
        except SceneError:
            raise SceneError(
                f"{root / n} is not a YCB-Video object and {meta_path} is missing: write "
                f'{OBJECTS_JSON} as [{{"name": "{n}", "id": 1, "mass_g": 100, '
                f'"symmetric": false}}, ...]'
            ) from None
    return infos


def _check_files(folder: Path) -> None:
    missing = [f for f in REQUIRED_FILES if not (folder / f).exists()]
    if missing:
        raise SceneError(f"model folder {folder} lacks {', '.join(missing)} (YCB-Video layout)")


def convex_parts(vertices: np.ndarray, faces: np.ndarray, max_parts: int = 16) -> list[np.ndarray]:
    """V-HACD convex decomposition, cached by mesh content; the convex hull if V-HACD is missing."""
    key = content_key([vertices.astype(np.float64), faces.astype(np.int64)], length=24)
    path = cache_root() / "collision" / f"{key}_{max_parts}.npz"
    parts = memoised(path, lambda: _decomposed(vertices, faces, max_parts))
    return [parts[k] for k in sorted(parts, key=lambda s: int(s.split("_")[1]))]


def _decomposed(vertices: np.ndarray, faces: np.ndarray, max_parts: int) -> dict[str, np.ndarray]:
    mesh = trimesh.Trimesh(vertices, faces)
    try:
        parts = [
            np.asarray(p["vertices"])
            for p in trimesh.decomposition.convex_decomposition(mesh, maxConvexHulls=max_parts)
        ]
    except (ImportError, ValueError) as exc:
        warnings.warn(
            f"convex decomposition unavailable ({exc}); using the convex hull", stacklevel=3
        )
        parts = [np.asarray(mesh.convex_hull.vertices)]
    return {f"part_{k}": p for k, p in enumerate(parts)}


def read_model(folder: Path, info: ObjectInfo) -> ObjectModel:
    folder = Path(folder)
    _check_files(folder)
    loaded = trimesh.load(folder / "textured.obj", process=False, force="mesh")
    uv = getattr(loaded.visual, "uv", None)
    if uv is None or len(uv) != len(loaded.vertices):
        raise SceneError(f"{folder / 'textured.obj'} has no texture coordinates (vt lines)")
    texture = np.asarray(Image.open(folder / "texture_map.png").convert("RGB"))
    vertices = np.asarray(loaded.vertices, dtype=np.float64)
    faces = np.asarray(loaded.faces, dtype=np.int64)
    if np.abs(vertices).max() > 2.0:
        raise SceneError(
            f"{folder / 'textured.obj'} spans {np.abs(vertices).max():.0f} units: models must be "
            "in metres (YCB-Video's are); convert millimetres by dividing by 1000"
        )
    points_file = folder / "points.xyz"
    points = (
        np.loadtxt(points_file, dtype=np.float64).reshape(-1, 3)
        if points_file.exists()
        else sample_surface_points(vertices, faces, seed=info.id)
    )
    collision_file = folder / "collision.npz"
    if collision_file.exists():
        with np.load(collision_file) as z:
            collision = [z[k] for k in sorted(z.files, key=lambda s: int(s.split("_")[1]))]
    else:
        collision = convex_parts(vertices, faces)
    return ObjectModel(
        info=info,
        vertices=vertices,
        faces=faces,
        uv=np.asarray(uv, np.float64),
        texture=texture,
        collision=collision,
        points=points,
    )


def _write_obj(path: Path, model: ObjectModel) -> None:
    lines = ["# written by scenes.objects.ycb_layout", "mtllib textured.mtl", "usemtl material_0"]
    lines += [f"v {x:.9g} {y:.9g} {z:.9g}" for x, y, z in model.vertices]
    lines += [f"vt {u:.9g} {v:.9g}" for u, v in model.uv]
    lines += [f"f {a}/{a} {b}/{b} {c}/{c}" for a, b, c in model.faces + 1]
    path.write_text("\n".join(lines) + "\n")
    (path.parent / "textured.mtl").write_text(
        "newmtl material_0\nKa 1 1 1\nKd 1 1 1\nKs 0 0 0\nmap_Kd texture_map.png\n"
    )


def write_models(models: list[ObjectModel], out: Path, overwrite: bool = False) -> Path:
    """Write `models` under OUT/models/ in the YCB-Video layout; never overwrites unless asked."""
    root = Path(out) / "models"
    for model in models:
        folder = root / model.name
        if folder.exists() and not overwrite:
            raise SceneError(
                f"{folder} exists; choose another folder or pass overwrite=True (--force)"
            )
    for model in models:
        folder = root / model.name
        folder.mkdir(parents=True, exist_ok=True)
        _write_obj(folder / "textured.obj", model)
        Image.fromarray(model.texture).save(folder / "texture_map.png")
        np.savetxt(folder / "points.xyz", model.points, fmt="%.9g")
        np.savez(
            folder / "collision.npz", **{f"part_{k}": p for k, p in enumerate(model.collision)}
        )
    meta = [
        {
            "name": m.name,
            "id": m.info.id,
            "mass_g": m.info.mass_g,
            "symmetric": m.info.symmetric,
            "shape": m.info.shape,
            "size_mm": list(m.info.size_mm),
        }
        for m in models
    ]
    (root / OBJECTS_JSON).write_text(json.dumps(meta, indent=1))
    return root
