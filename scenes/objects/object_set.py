"""An object set: the embedded procedural proxies, or models read from a YCB-Video-layout folder."""

from __future__ import annotations

from functools import cache
from pathlib import Path

from scenes.errors import SceneError
from scenes.objects import procedural, ycb_layout
from scenes.objects.model import ObjectModel
from scenes.objects.registry import YCB_VIDEO_OBJECTS, ObjectInfo


@cache
def embedded_model(name: str) -> ObjectModel:
    """The procedural proxy, built once per process: the build is deterministic."""
    return procedural.build_object(name)


class ObjectSet:
    """Named object models, built or read on first use and kept."""

    def __init__(self, infos: list[ObjectInfo], models_dir: Path | None = None):
        ids = [i.id for i in infos]
        if len(set(ids)) != len(ids):
            raise SceneError(f"object ids must be unique, got {ids}")
        self.infos = list(infos)
        self.models_dir = None if models_dir is None else ycb_layout.models_root(models_dir)
        self._models: dict[str, ObjectModel] = {}

    @classmethod
    def embedded(cls) -> ObjectSet:
        return cls(list(YCB_VIDEO_OBJECTS))

    @classmethod
    def from_dir(cls, path: Path) -> ObjectSet:
        return cls(ycb_layout.read_infos(path), models_dir=Path(path))

    @classmethod
    def load(cls, models: Path | str | None = None) -> ObjectSet:
        """`None` is the embedded set; a path is a folder in the YCB-Video layout."""
        return cls.embedded() if models is None else cls.from_dir(Path(models))

    @property
    def names(self) -> list[str]:
        return [i.name for i in self.infos]

    def info(self, name: str) -> ObjectInfo:
        for i in self.infos:
            if i.name == name:
                return i
        raise SceneError(f"unknown object {name!r}; this object set has: {', '.join(self.names)}")

    def get(self, name: str) -> ObjectModel:
        info = self.info(name)
        if name not in self._models:
            if self.models_dir is None:
                self._models[name] = embedded_model(name)
            else:
                self._models[name] = ycb_layout.read_model(self.models_dir / name, info)
        return self._models[name]

    def __len__(self) -> int:
        return len(self.infos)
