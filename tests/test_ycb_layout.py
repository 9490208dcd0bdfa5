import json

import numpy as np
import pytest

from scenes.errors import SceneError
from scenes.objects.object_set import ObjectSet
from scenes.objects.procedural import build_object
from scenes.objects.ycb_layout import read_infos, read_model, write_models

OBJECTS = ["025_mug", "003_cracker_box", "011_banana"]


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    out = tmp_path_factory.mktemp("ycb")
    write_models([build_object(n) for n in OBJECTS], out)
    return out


def test_layout_files(exported):
    for name in OBJECTS:
        folder = exported / "models" / name
        for f in ("textured.obj", "textured.mtl", "texture_map.png", "points.xyz"):
            assert (folder / f).exists(), f
    assert [
        m["name"] for m in json.loads((exported / "models/objects.json").read_text())
    ] == OBJECTS


@pytest.mark.parametrize("name", OBJECTS)
def test_written_and_read_back_is_the_same_model(exported, name):
    original = build_object(name)
    loaded = read_model(exported / "models" / name, original.info)
    # Faces may come back in another vertex order; compare the triangles themselves.
    tri_a = np.sort(original.vertices[original.faces].reshape(-1, 9), axis=0)
    tri_b = np.sort(loaded.vertices[loaded.faces].reshape(-1, 9), axis=0)
    assert np.abs(tri_a - tri_b).max() < 1e-8
    uv_a = np.sort(original.uv[original.faces].reshape(-1, 6), axis=0)
    uv_b = np.sort(loaded.uv[loaded.faces].reshape(-1, 6), axis=0)
    assert np.abs(uv_a - uv_b).max() < 1e-8
    assert np.array_equal(original.texture, loaded.texture)
    assert np.abs(original.points - loaded.points).max() < 1e-8
    assert len(loaded.collision) == len(original.collision)
    assert original.mass_properties.inertia == pytest.approx(
        loaded.mass_properties.inertia, rel=1e-6
    )


def test_object_set_reads_the_folder(exported):
    objects = ObjectSet.load(exported)
    assert objects.names == sorted(OBJECTS)
    assert objects.info("025_mug").mass_g == 118


def test_never_overwrites(exported):
    with pytest.raises(SceneError, match="exists"):
        write_models([build_object("025_mug")], exported)


def test_missing_file_is_named(tmp_path):
    write_models([build_object("025_mug")], tmp_path)
    (tmp_path / "models/025_mug/texture_map.png").unlink()
    info = read_infos(tmp_path)[0]
    with pytest.raises(SceneError, match="texture_map.png"):
        read_model(tmp_path / "models/025_mug", info)


def test_unknown_object_without_metadata_explains_objects_json(tmp_path):
    write_models([build_object("025_mug")], tmp_path)
    (tmp_path / "models/objects.json").unlink()
    (tmp_path / "models/025_mug").rename(tmp_path / "models/my_cup")
    with pytest.raises(SceneError, match="objects.json"):
        read_infos(tmp_path)


def test_millimetre_models_are_refused(tmp_path):
    write_models([build_object("061_foam_brick")], tmp_path)
    obj = tmp_path / "models/061_foam_brick/textured.obj"
    lines = [
        " ".join(["v"] + [str(float(x) * 1000) for x in ln.split()[1:]])
        if ln.startswith("v ")
        else ln
        for ln in obj.read_text().splitlines()
    ]
    obj.write_text("\n".join(lines))
    with pytest.raises(SceneError, match="metres"):
        read_model(obj.parent, read_infos(tmp_path)[0])


def test_empty_folder(tmp_path):
    with pytest.raises(SceneError, match="no models"):
        ObjectSet.load(tmp_path)
