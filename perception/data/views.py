"""Training crops from many cheap views (`scenes.views`): each chunk of views is one compiled
world, cut into instance crops exactly as frames are (`crop_instance`) and written as a
complete `CropCache` folder; a stopped run resumes at the first missing chunk.

    DATA/<split>/views.json          what the split was made with
    DATA/<split>/chunk_00000/ ...    one CropCache per chunk of views
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from perception.data.crops import DEFAULT_CROP, CropCache, CropConfig, crop_instance

MARKER = "views.json"


class ViewsMismatch(ValueError):
    """The split holds views made with other settings: mixing them would corrupt it."""


@dataclass(frozen=True)
class ViewsConfig:
    out: Path  # the BOP data root (its models/ are written once, as perception.generate does)
    views: int
    seed: int = 0
    split: str = "views"
    views_per_chunk: int = 100  # one compiled world (table texture) per chunk
    placement: str = "rest"  # or "random" (scenes.views.PLACEMENTS)
    models: Path | None = None
    workers: int | None = None  # processes (default: every core)
    crop: CropConfig = field(default_factory=lambda: DEFAULT_CROP)
    progress: bool = True

    def __post_init__(self) -> None:
        if self.views < 1 or self.views_per_chunk < 1:
            raise ValueError(f"views and views_per_chunk must be positive, got {self.views}")

    @property
    def chunks(self) -> int:
        return -(-self.views // self.views_per_chunk)


def is_views_split(folder: Path) -> bool:
    return (Path(folder) / MARKER).exists()


def chunk_folders(folder: Path) -> list[Path]:
    """The split's complete chunks, in order."""
    return sorted(p.parent for p in Path(folder).glob("chunk_*/meta.json"))


def chunk_seed(seed: int, chunk: int) -> int:
    return int(np.random.SeedSequence([seed, chunk, 0x76696577]).generate_state(1)[0])


def _settings(cfg: ViewsConfig) -> dict:
    return {
        "seed": cfg.seed,
        "views_per_chunk": cfg.views_per_chunk,
        "models": str(cfg.models) if cfg.models else None,
        "crop": asdict(cfg.crop),
        "placement": cfg.placement,
    }


def _render_chunk(job: tuple) -> tuple[int, int]:
    folder, chunk, seed, n_views, models, crop_cfg, placement = job
    from scenes import ObjectSet
    from scenes.views import ViewConfig, ViewSampler

    crop_cfg = CropConfig(**crop_cfg)
    s = chunk_seed(seed, chunk)
    rng = np.random.default_rng(s)
    rows: dict[str, list] = {k: [] for k in CropCache.FILES}
    c = crop_cfg.cache_points
    with ViewSampler(ObjectSet.load(models), s, ViewConfig(placement=placement)) as sampler:
        for _ in range(n_views):
            frame = sampler.render(rng)
            for o in frame.objects:
                if o.px_count_visible < crop_cfg.min_points:
                    continue
                crop, pts, choose, total = crop_instance(
                    frame.rgb, frame.depth, o.mask_visible, frame.K, o.bbox_visible, crop_cfg, rng
                )
                if total < crop_cfg.min_points:
                    continue
                m = len(pts)
                padded_pts = np.zeros((c, 3), np.float32)
                padded_choose = np.zeros(c, np.int32)
                padded_pts[:m], padded_choose[:m] = pts, choose
                pose = o.model_to_camera
                for k, v in (
                    ("rgb", crop),
                    ("points", padded_pts),
                    ("choose", padded_choose),
                    ("count", m),
                    ("obj_id", o.obj_id),
                    ("pose", pose[:3, :4]),
                    ("visib_fract", -1.0),  # not rendered: the crops keep every instance seen
                ):
                    rows[k].append(v)
    dtypes = {"count": np.int32, "obj_id": np.int32, "pose": np.float64}
    arrays = {k: np.asarray(v, dtype=dtypes.get(k, None)) for k, v in rows.items()}
    arrays["visib_fract"] = arrays["visib_fract"].astype(np.float32)
    meta = {"crop": asdict(crop_cfg), "chunk": chunk, "views": n_views, "seed": s}
    CropCache.write(Path(folder) / f"chunk_{chunk:05d}", arrays, meta)
    return chunk, len(arrays["count"])


def generate_views(cfg: ViewsConfig) -> dict:
    """Render the split's missing chunks; returns a summary (chunks, instances, rate)."""
    from perception.data import bop
    from scenes import ObjectSet

    out = Path(cfg.out)
    folder = out / cfg.split
    settings = _settings(cfg)
    marker = folder / MARKER
    if marker.exists():
        previous = json.loads(marker.read_text())
        if {k: previous.get(k) for k in settings} != settings:
            raise ViewsMismatch(
                f"{folder} holds views made with {previous}; resume with the same arguments "
                "or write to another --split"
            )
    folder.mkdir(parents=True, exist_ok=True)
    bop.atomic_write_json(marker, settings)
    if not (out / "models" / "models_info.json").exists():
        objects = ObjectSet.load(cfg.models)
        bop.write_models(out, [objects.get(n) for n in objects.names])
    done = {int(p.name.split("_")[1]) for p in chunk_folders(folder)}
    models = str(cfg.models) if cfg.models else None
    jobs = []
    for chunk in range(cfg.chunks):
        if chunk in done:
            continue
        n = min(cfg.views_per_chunk, cfg.views - chunk * cfg.views_per_chunk)
        jobs.append((str(folder), chunk, cfg.seed, n, models, asdict(cfg.crop), cfg.placement))
    start = time.perf_counter()
    instances = _run(jobs, cfg)
    elapsed = time.perf_counter() - start
    total = sum(CropCache(p).meta["instances"] for p in chunk_folders(folder))
    return {
        "chunks": cfg.chunks,
        "rendered_now": len(jobs),
        "instances": total,
        "seconds": elapsed,
        "instances_per_second": instances / elapsed if jobs and elapsed > 0 else None,
    }


def _run(jobs: list[tuple], cfg: ViewsConfig) -> int:
    from tqdm import tqdm

    from perception.data.generation import run_jobs

    bar = tqdm(
        total=cfg.chunks,
        initial=cfg.chunks - len(jobs),
        unit="chunk",
        disable=not cfg.progress,
        desc=f"{cfg.split} ({cfg.views_per_chunk} views a chunk)",
    )
    instances = 0
    for _, n in run_jobs(_render_chunk, jobs, cfg.workers):
        instances += n
        bar.update(1)
    bar.close()
    return instances
