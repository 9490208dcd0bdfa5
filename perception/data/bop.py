"""The BOP dataset format: writing our rendered frames into it and reading any BOP dataset back.

    DIR/models/obj_XXXXXX.ply, DIR/models/models_info.json        (millimetres)
    DIR/<split>/<scene_id:06d>/rgb/<im_id:06d>.png
                              /depth/<im_id:06d>.png               (uint16, mm / depth_scale)
                              /mask_visib/<im_id:06d>_<gt:06d>.png
                              /scene_camera.json  /scene_gt.json  /scene_gt_info.json

Object ids are the YCB-Video ids (1..21), as in BOP's YCB-V. Every file is
written to a temporary name and moved into place, so a stop never leaves a
half-written file.
"""

from __future__ import annotations

import io
import json
import os
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import trimesh

from perception.errors import PerceptionError
from scenes.frame import Frame
from scenes.objects.model import ObjectModel

DEPTH_SCALE = 0.1  # BOP's YCB-V convention: one depth unit is 0.1 mm


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_bytes(data)
    os.replace(tmp, path)


def atomic_write_json(path: Path, obj) -> None:
    _atomic_write_bytes(Path(path), json.dumps(obj, indent=1, sort_keys=True).encode())


# --- models -------------------------------------------------------------------------------


def write_models(root: Path, models: list[ObjectModel]) -> None:
    """models/obj_XXXXXX.ply in millimetres with texture coordinates, its texture
    obj_XXXXXX.png (named in the PLY's TextureFile comment, as BOP's YCB-V models), and
    models_info.json."""
    from PIL import Image

    folder = Path(root) / "models"
    folder.mkdir(parents=True, exist_ok=True)
    info = {}
    for m in models:
        name = f"obj_{m.info.id:06d}"
        image = Image.fromarray(m.texture)
        visual = trimesh.visual.TextureVisuals(
            uv=m.uv, material=trimesh.visual.material.SimpleMaterial(image=image)
        )
        mesh = trimesh.Trimesh(m.vertices * 1000.0, m.faces, visual=visual, process=False)
        ply = mesh.export(file_type="ply")
        head, _, body = ply.partition(b"\n")  # "ply", then the format line
        ply = (
            head
            + b"\n"
            + body.replace(
                b"element vertex", f"comment TextureFile {name}.png\nelement vertex".encode(), 1
            )
        )
        png = io.BytesIO()
        image.save(png, format="PNG")
        _atomic_write_bytes(folder / f"{name}.png", png.getvalue())
        _atomic_write_bytes(folder / f"{name}.ply", ply)
        lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
        info[str(m.info.id)] = {
            "diameter": m.diameter * 1000.0,
            "min_x": lo[0],
            "min_y": lo[1],
            "min_z": lo[2],
            "size_x": hi[0] - lo[0],
            "size_y": hi[1] - lo[1],
            "size_z": hi[2] - lo[2],
            "name": m.name,
            "ycbv_symmetric": m.info.symmetric,  # ADD-S instead of ADD in ADD(S)
        }
    atomic_write_json(
        folder / "models_info.json",
        {
            k: {a: float(v) if isinstance(v, np.floating) else v for a, v in d.items()}
            for k, d in info.items()
        },
    )


@dataclass(frozen=True)
class BopModel:
    obj_id: int
    name: str
    points: np.ndarray  # (N, 3) metres, uniform surface sample
    normals: np.ndarray  # (N, 3) outward unit normals at those points
    diameter: float  # metres
    symmetric: bool


def read_models(root: Path, n_points: int = 2620) -> dict[int, BopModel]:
    folder = Path(root) / "models"
    info_path = folder / "models_info.json"
    if not info_path.exists():
        raise FileNotFoundError(f"{info_path} is missing: not a BOP dataset root")
    info = json.loads(info_path.read_text())
    models = {}
    for key, entry in info.items():
        obj_id = int(key)
        mesh = trimesh.load(folder / f"obj_{obj_id:06d}.ply", process=False, force="mesh")
        verts = np.asarray(mesh.vertices, dtype=np.float64) / 1000.0
        scaled = trimesh.Trimesh(verts, np.asarray(mesh.faces), process=False)
        pts, faces = trimesh.sample.sample_surface(scaled, n_points, seed=obj_id)
        normals = np.asarray(scaled.face_normals[faces], dtype=np.float64)
        # Real YCB-V marks symmetry with symmetries_*; ours with ycbv_symmetric.
        sym = bool(
            entry.get(
                "ycbv_symmetric", "symmetries_continuous" in entry or "symmetries_discrete" in entry
            )
        )
        models[obj_id] = BopModel(
            obj_id,
            entry.get("name", f"obj_{obj_id:06d}"),
            np.asarray(pts, dtype=np.float64),
            normals,
            float(entry["diameter"]) / 1000.0,
            sym,
        )
    return models


# --- frames -------------------------------------------------------------------------------


def object_entries(root: Path, ids: list[int] | None = None) -> list[dict]:
    """The object set a network serves, as checkpoints store it: {"id", "name", "symmetric"}
    for `ids` (default: every model in ROOT/models), in that order."""
    models = read_models(root, n_points=8)
    ids = list(ids) if ids else sorted(models)
    unknown = [i for i in ids if i not in models]
    if unknown:
        raise PerceptionError(
            f"objects {unknown} are not in {root}/models (it has {sorted(models)}); "
            "pass ids that are, or another --data"
        )
    return [{"id": i, "name": models[i].name, "symmetric": models[i].symmetric} for i in ids]


def scene_dir(root: Path, split: str, scene_id: int) -> Path:
    return Path(root) / split / f"{scene_id:06d}"


def _png(image: np.ndarray) -> bytes:
    ok, buf = cv2.imencode(".png", image)
    if not ok:
        raise OSError(f"could not encode a {image.shape} {image.dtype} image as PNG")
    return buf.tobytes()


def write_encoded(folder: Path, files: dict[str, bytes]) -> None:
    """A frame's files from `encode_frame` (path in `folder` -> contents), each atomically."""
    for sub in ("rgb", "depth", "mask_visib"):
        (Path(folder) / sub).mkdir(parents=True, exist_ok=True)
    for name, data in files.items():
        path = Path(folder) / name
        path.parent.mkdir(parents=True, exist_ok=True)
        _atomic_write_bytes(path, data)


def write_frame(folder: Path, im_id: int, frame: Frame) -> dict:
    """Write one frame's images; returns its scene_camera, scene_gt and scene_gt_info entries."""
    files, entry = encode_frame(im_id, frame)
    write_encoded(folder, files)
    return entry


def encode_frame(im_id: int, frame: Frame) -> tuple[dict[str, bytes], dict]:
    """One frame's PNGs by their path in its scene folder (rgb/, depth/, mask_visib/), and its
    scene_camera, scene_gt and scene_gt_info entries: what `write_frame` writes, as bytes that
    can travel from the process that rendered them."""
    files = {f"rgb/{im_id:06d}.png": _png(frame.rgb[..., ::-1])}
    depth_units = np.round(frame.depth * 1000.0 / DEPTH_SCALE)
    if depth_units.max() > np.iinfo(np.uint16).max:
        raise ValueError(f"depth beyond {65535 * DEPTH_SCALE / 1000:.1f} m cannot be stored")
    files[f"depth/{im_id:06d}.png"] = _png(depth_units.astype(np.uint16))
    gts, infos = [], []
    for k, o in enumerate(frame.objects):
        files[f"mask_visib/{im_id:06d}_{k:06d}.png"] = _png(o.mask_visible.astype(np.uint8) * 255)
        m2c = o.model_to_camera
        gts.append(
            {
                "obj_id": o.obj_id,
                "cam_R_m2c": m2c[:3, :3].ravel().tolist(),
                "cam_t_m2c": (m2c[:3, 3] * 1000.0).tolist(),
            }
        )
        infos.append(
            {
                "bbox_visib": list(o.bbox_visible),
                "px_count_visib": o.px_count_visible,
                "px_count_all": o.px_count_all if o.px_count_all is not None else -1,
                "visib_fract": o.visib_fract if o.visib_fract is not None else -1.0,
                # not BOP's: the occlusion figure's invisible surface share (scenes.visibility)
                "invisib_surface": (o.invisib_surface if o.invisib_surface is not None else -1.0),
            }
        )
    K = frame.K
    camera = {
        "cam_K": K.ravel().tolist(),
        "depth_scale": DEPTH_SCALE,
        "cam_R_w2c": np.linalg.inv(frame.camera_to_world)[:3, :3].ravel().tolist(),
        "cam_t_w2c": (np.linalg.inv(frame.camera_to_world)[:3, 3] * 1000).tolist(),
        "width": frame.intrinsics.width,
        "height": frame.intrinsics.height,
    }
    return files, {"camera": camera, "gt": gts, "gt_info": infos}


def write_scene_jsons(folder: Path, entries: dict[int, dict]) -> None:
    """scene_camera/gt/gt_info.json from the per-frame entries of `write_frame`."""
    keys = sorted(entries)
    atomic_write_json(folder / "scene_camera.json", {str(i): entries[i]["camera"] for i in keys})
    atomic_write_json(folder / "scene_gt.json", {str(i): entries[i]["gt"] for i in keys})
    atomic_write_json(folder / "scene_gt_info.json", {str(i): entries[i]["gt_info"] for i in keys})


# --- reading ------------------------------------------------------------------------------


@dataclass(frozen=True)
class BopInstance:
    """One annotated object in one image."""

    scene_id: int
    im_id: int
    gt_index: int
    obj_id: int
    R: np.ndarray  # model to camera
    t: np.ndarray  # metres
    bbox_visib: tuple[int, int, int, int]
    px_count_visib: int
    visib_fract: float
    invisib_surface: float = -1.0  # -1: not recorded (data sets written before it)


class BopSplit:
    """Index of one split of a BOP dataset: images, cameras and annotated instances."""

    def __init__(self, root: Path, split: str):
        self.root = Path(root)
        self.split = split
        folder = self.root / split
        if not folder.is_dir():
            raise FileNotFoundError(f"{folder} does not exist: no split {split!r} in {self.root}")
        self.scene_ids = sorted(
            int(p.name) for p in folder.iterdir() if p.is_dir() and (p / "scene_gt.json").exists()
        )
        self.cameras: dict[tuple[int, int], dict] = {}
        self.instances: list[BopInstance] = []
        for sid in self.scene_ids:
            d = scene_dir(self.root, split, sid)
            cams = json.loads((d / "scene_camera.json").read_text())
            gts = json.loads((d / "scene_gt.json").read_text())
            info_path = d / "scene_gt_info.json"
            infos = json.loads(info_path.read_text()) if info_path.exists() else {}
            for key, cam in cams.items():
                self.cameras[(sid, int(key))] = cam
            for key, gt_list in gts.items():
                im_id = int(key)
                for k, gt in enumerate(gt_list):
                    info = infos.get(key, [{}] * len(gt_list))[k]
                    self.instances.append(
                        BopInstance(
                            scene_id=sid,
                            im_id=im_id,
                            gt_index=k,
                            obj_id=int(gt["obj_id"]),
                            R=np.asarray(gt["cam_R_m2c"], dtype=np.float64).reshape(3, 3),
                            t=np.asarray(gt["cam_t_m2c"], dtype=np.float64) / 1000.0,
                            bbox_visib=tuple(int(v) for v in info.get("bbox_visib", (-1,) * 4)),
                            px_count_visib=int(info.get("px_count_visib", -1)),
                            visib_fract=float(info.get("visib_fract", -1.0)),
                            invisib_surface=float(info.get("invisib_surface", -1.0)),
                        )
                    )

    @property
    def images(self) -> list[tuple[int, int]]:
        return sorted(self.cameras)

    def K(self, scene_id: int, im_id: int) -> np.ndarray:
        return np.asarray(self.cameras[(scene_id, im_id)]["cam_K"], dtype=np.float64).reshape(3, 3)

    def rgb(self, scene_id: int, im_id: int) -> np.ndarray:
        d = scene_dir(self.root, self.split, scene_id)
        path = next((d / "rgb").glob(f"{im_id:06d}.*"))  # real BOP sets use .png or .jpg
        return cv2.imread(str(path), cv2.IMREAD_COLOR)[..., ::-1].copy()

    def depth(self, scene_id: int, im_id: int) -> np.ndarray:
        """Metres, float32."""
        d = scene_dir(self.root, self.split, scene_id)
        raw = cv2.imread(str(d / "depth" / f"{im_id:06d}.png"), cv2.IMREAD_UNCHANGED)
        scale = float(self.cameras[(scene_id, im_id)].get("depth_scale", 1.0))
        return (raw.astype(np.float32) * scale / 1000.0).astype(np.float32)

    def mask_visib(self, inst: BopInstance) -> np.ndarray:
        d = scene_dir(self.root, self.split, inst.scene_id)
        path = d / "mask_visib" / f"{inst.im_id:06d}_{inst.gt_index:06d}.png"
        return cv2.imread(str(path), cv2.IMREAD_GRAYSCALE) > 127

    def instances_of(self, scene_id: int, im_id: int) -> list[BopInstance]:
        return [i for i in self.instances if i.scene_id == scene_id and i.im_id == im_id]
