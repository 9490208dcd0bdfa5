import numpy as np
import pytest

from perception.data import bop
from perception.data.generation import GenerationConfig, GenerationMismatch, frame_seed, generate
from scenes import Randomization, build_scene


@pytest.fixture(scope="module")
def dataset(tmp_path_factory):
    root = tmp_path_factory.mktemp("bop")
    generate(GenerationConfig(root, frames=3, seed=5, workers=1, progress=False))
    return root


@pytest.mark.slow
def test_written_and_read_back_is_identical(dataset):
    split = bop.BopSplit(dataset, "train")
    assert split.images == [(0, 0), (0, 1), (0, 2)]
    for scene_id, im_id in split.images:
        with build_scene(
            "ycb_table", seed=frame_seed(5, im_id), randomization=Randomization.full()
        ) as s:
            frame = s.render(amodal=True)
        assert np.array_equal(split.rgb(scene_id, im_id), frame.rgb)
        # Half a depth unit (0.05 mm), plus float32 rounding at 4 m.
        assert np.abs(split.depth(scene_id, im_id) - frame.depth).max() <= 0.5e-4 + 1e-6
        assert split.K(scene_id, im_id) == pytest.approx(frame.K)
        instances = split.instances_of(scene_id, im_id)
        assert [i.obj_id for i in instances] == [o.obj_id for o in frame.objects]
        for inst, gt in zip(instances, frame.objects, strict=True):
            assert inst.R == pytest.approx(gt.model_to_camera[:3, :3], abs=1e-12)
            assert inst.t == pytest.approx(gt.model_to_camera[:3, 3], abs=1e-12)
            assert np.array_equal(split.mask_visib(inst), gt.mask_visible)
            assert inst.visib_fract == pytest.approx(gt.visib_fract)
            assert inst.bbox_visib == gt.bbox_visible


def test_models_are_written_in_millimetres_and_read_back_in_metres(dataset):
    models = bop.read_models(dataset)
    assert sorted(models) == list(range(1, 22))
    mug = models[14]
    assert mug.name == "025_mug" and not mug.symmetric and models[13].symmetric
    assert 0.10 < mug.diameter < 0.14
    assert np.ptp(mug.points[:, 2]) == pytest.approx(0.082, abs=0.002)


@pytest.mark.slow
def test_resume_renders_only_what_is_missing(dataset, tmp_path):
    root = tmp_path / "resumed"
    generate(GenerationConfig(root, frames=2, seed=5, workers=1, progress=False))
    (root / "train/000000/.records/000001.json").unlink()  # as if killed mid-frame
    summary = generate(GenerationConfig(root, frames=3, seed=5, workers=1, progress=False))
    assert summary["rendered_now"] == 2
    a, b = bop.BopSplit(root, "train"), bop.BopSplit(dataset, "train")
    assert [i.t.tolist() for i in a.instances] == [i.t.tolist() for i in b.instances]
    assert np.array_equal(a.rgb(0, 1), b.rgb(0, 1))


def test_other_settings_never_mix_into_a_dataset(dataset):
    with pytest.raises(GenerationMismatch, match="same arguments"):
        generate(GenerationConfig(dataset, frames=3, seed=6, workers=1, progress=False))


@pytest.mark.slow
def test_models_carry_their_texture_for_verification(tmp_path):
    from perception.verification.models import from_bop, from_object_set
    from scenes import ObjectSet

    objects = ObjectSet.load(None)
    names = ["003_cracker_box", "025_mug"]
    bop.write_models(tmp_path, [objects.get(n) for n in names])
    assert (tmp_path / "models" / "obj_000002.png").exists()
    read = {m.name: m for m in from_bop(tmp_path).values()}
    direct = from_object_set(None, names)
    for n in names:
        # The same samples with the same texture colours, from the PLY and PNG in millimetres.
        assert np.allclose(read[n].points, direct[n].points, atol=1e-6)
        assert np.allclose(read[n].colours, direct[n].colours, atol=1e-6)
        assert read[n].textured
