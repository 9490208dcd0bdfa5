"""A recording read back with rerun's own reader: which entities it holds over time, its static
meshes, the layout it opens in, and the episode summary; and any archetype's values."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


@dataclass
class RecordingContents:
    entities: dict[str, dict[str, int]] = field(default_factory=dict)  # path -> timeline -> rows
    static: set[str] = field(default_factory=set)
    meshes: dict[str, dict] = field(default_factory=dict)  # path -> vertices, textured
    views: list[str] = field(default_factory=list)  # the blueprint's view names
    summary: dict | None = None

    def frames(self, entity: str, timeline: str = "step") -> int:
        return self.entities.get(entity, {}).get(timeline, 0)


def _stream(path: Path, kind: str = "recording"):
    import rerun.chunk as rc

    if not Path(path).exists():
        raise FileNotFoundError(f"{path} does not exist")
    reader = rc.RrdReader(str(path))
    stores = reader.recordings() if kind == "recording" else reader.blueprints()
    for store in stores:
        yield from reader.stream(store=store)


def _column(batch, name: str) -> list | None:
    return batch.column(name).to_pylist() if name in batch.schema.names else None


def read_recording(path: Path) -> RecordingContents:
    out = RecordingContents()
    for chunk in _stream(path):
        entity = chunk.entity_path
        if entity.startswith("/__"):
            continue  # rerun's own properties
        if not chunk.is_static:
            per = out.entities.setdefault(entity, {})
            for timeline in chunk.timeline_names:
                per[timeline] = per.get(timeline, 0) + chunk.num_rows
            continue
        out.static.add(entity)
        batch = chunk.to_record_batch()
        vertices = _column(batch, "Mesh3D:vertex_positions")
        if vertices:
            out.meshes[entity] = {
                "vertices": len(vertices[-1]),
                "textured": bool(_column(batch, "Mesh3D:albedo_texture_buffer")),
            }
        if entity == "/episode/summary_json":
            text = batch.column("TextDocument:text").to_pylist()[-1]
            out.summary = json.loads(text[0] if isinstance(text, list) else text)
    for chunk in _stream(path, "blueprint"):
        batch = chunk.to_record_batch()
        if chunk.entity_path.startswith("/view/"):
            name = _column(batch, "ViewBlueprint:display_name")
            if name and name[-1]:
                out.views.append(name[-1][0] if isinstance(name[-1], list) else name[-1])
    return out


def component(path: Path, entity: str, column: str) -> list[tuple[dict, list]]:
    """Every logged value of one column (such as "Transform3D:translation") of one entity, with
    its times: [(timeline -> time, value), ...] in the order logged; sim_time in nanoseconds."""
    rows = []
    for chunk in _stream(path):
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        values = _column(batch, column)
        if values is None:
            continue
        # Times as integers: steps, and nanoseconds for sim_time and log_time.
        times = {
            t: batch.column(t).cast("int64").to_pylist()
            for t in chunk.timeline_names
            if t in batch.schema.names
        }
        for i, value in enumerate(values):
            if value is not None:
                rows.append(({t: v[i] for t, v in times.items()}, value))
    return rows


def latest(path: Path, entity: str, column: str, before: dict | None = None):
    """The last value of a column logged at or before `before` ({timeline: time}), as numpy when
    numeric; None when nothing was."""
    rows = component(path, entity, column)
    if before:
        ((timeline, limit),) = before.items()
        rows = [r for r in rows if timeline not in r[0] or r[0][timeline] <= limit]
    if not rows:
        return None
    value = rows[-1][1]
    try:
        return np.asarray(value, float)
    except (TypeError, ValueError):
        return value
