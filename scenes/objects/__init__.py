"""Object models: the YCB-Video registry, the procedural proxies, the YCB-Video layout on disk."""

from scenes.objects.model import ObjectModel
from scenes.objects.object_set import ObjectSet
from scenes.objects.registry import YCB_VIDEO_OBJECTS, ObjectInfo, get_object

__all__ = ["YCB_VIDEO_OBJECTS", "ObjectInfo", "ObjectModel", "ObjectSet", "get_object"]
