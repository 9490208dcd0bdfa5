import numpy as np
import pytest
import torch

from perception.data.bop import BopSplit
from perception.estimator import PoseEstimator
from perception.nn import checkpoint
from perception.train import main as train_main


@pytest.fixture(scope="module")
def trained(tiny_bop, tmp_path_factory):
    out = tmp_path_factory.mktemp("est")
    args = [
        "--data",
        str(tiny_bop),
        "--batch",
        "8",
        "--width",
        "0.25",
        "--quiet",
        "--eval-every",
        "100",
        "--steps",
        "5",
    ]
    assert train_main([*args, "--out", str(out / "w")]) == 0
    refiner = ["--stage", "refiner", "--estimator", str(out / "w" / "best.pt")]
    assert train_main([*args, "--out", str(out / "r"), *refiner]) == 0
    return out / "w" / "best.pt", out / "r" / "best.pt"


@pytest.fixture(scope="module")
def frame(tiny_bop):
    split = BopSplit(tiny_bop, "val")
    sid, iid = split.images[0]
    masks = {i.obj_id: split.mask_visib(i) for i in split.instances_of(sid, iid)}
    return split.rgb(sid, iid), split.depth(sid, iid), split.K(sid, iid), masks


@pytest.mark.slow
def test_estimate_returns_a_rigid_pose_per_object(trained, frame):
    est = PoseEstimator.from_checkpoint(trained[0], refiner=trained[1])
    rgb, depth, K, masks = frame
    poses = est.estimate(rgb, depth, K, masks, iterations=2)
    assert len(poses) + len(poses.skipped) == len(masks)
    for name, (R, t, score, confident) in poses.items():
        assert name in est.object_names
        assert np.allclose(R @ R.T, np.eye(3), atol=1e-5) and t.shape == (3,)
        assert 0.3 < t[2] < 2.0 and score > 0 and isinstance(confident, bool)
    again = est.estimate(rgb, depth, K, masks, iterations=2)
    for name in poses:
        assert np.array_equal(poses[name].R, again[name].R)


@pytest.mark.slow
def test_bad_input_is_explained(trained, frame):
    est = PoseEstimator.from_checkpoint(trained[0])
    rgb, depth, K, masks = frame
    with pytest.raises(ValueError, match="millimetres"):
        est.estimate(rgb, depth * 1000, K, masks)
    with pytest.raises(KeyError, match="not trained on"):
        est.estimate(rgb, depth, K, {"999_teapot": next(iter(masks.values()))})
    tiny = np.zeros(depth.shape, bool)
    tiny[200:204, 300:304] = True
    key = next(iter(masks))
    result = est.estimate(rgb, depth, K, {key: tiny})
    assert len(result) == 0 and "needed" in next(iter(result.skipped.values()))


@pytest.mark.slow
def test_checkpoints_of_another_kind_are_refused(trained, tmp_path):
    with pytest.raises(checkpoint.CheckpointError, match="refiner network"):
        PoseEstimator.from_checkpoint(trained[1])
    other = checkpoint.load(trained[1])
    other["objects"] = other["objects"][:3]
    torch.save(other, tmp_path / "r.pt")
    with pytest.raises(checkpoint.CheckpointError, match="another object set"):
        PoseEstimator.from_checkpoint(trained[0], refiner=tmp_path / "r.pt")


def test_the_shipped_weights_load_without_a_path_and_locate_objects(tiny_bop):
    est = PoseEstimator.from_checkpoint()
    assert est.refiner is not None and len(est.object_names) == 21
    split = BopSplit(tiny_bop, "val")
    errors = []
    for sid, iid in split.images:
        insts = [i for i in split.instances_of(sid, iid) if i.visib_fract > 0.5]
        masks = {i.obj_id: split.mask_visib(i) for i in insts}
        rgb, depth, K = split.rgb(sid, iid), split.depth(sid, iid), split.K(sid, iid)
        poses = est.estimate(rgb, depth, K, masks, verify=False)  # the network itself
        for i in insts:
            name = est.object_names[est.by_id[i.obj_id]]
            if name in poses:
                errors.append(np.linalg.norm(poses[name].t - i.t))
    # The shipped network places objects to about a centimetre (median 0.9 cm on val).
    assert len(errors) >= 5 and np.median(errors) < 0.03


def test_poses_are_of_the_users_models_where_those_lie_in_other_frames(tiny_bop):
    """A scan in its own frame (here an embedded model turned and shifted): the network's pose
    of its training model is carried over, so that the user's model lands where it sees it."""
    from scipy.spatial.transform import Rotation

    from perception.verification.appearance import TexturedModel
    from perception.verification.verifier import PoseVerifier
    from scenes.objects.object_set import embedded_model

    split = BopSplit(tiny_bop, "val")
    sid, iid = split.images[0]
    insts = [i for i in split.instances_of(sid, iid) if i.visib_fract > 0.5]
    rgb, depth, K = split.rgb(sid, iid), split.depth(sid, iid), split.K(sid, iid)
    plain = PoseEstimator.from_checkpoint()
    masks = {plain.object_names[plain.by_id[i.obj_id]]: split.mask_visib(i) for i in insts}
    before = plain.estimate(rgb, depth, K, masks, verify=False)
    # the drill: no near-symmetry, so that its frame has one answer; the box stays as it is
    moved, kept = "035_power_drill", "004_sugar_box"
    assert {moved, kept} <= set(before)
    T_user = np.eye(4)
    T_user[:3, :3] = Rotation.from_euler("xyz", [90, 0, 35], degrees=True).as_matrix()
    T_user[:3, 3] = [0.02, -0.05, 0.01]
    models = {}
    for name in masks:
        mesh = embedded_model(name).trimesh()
        if name == moved:
            mesh.apply_transform(T_user)
        models[name] = TexturedModel.from_mesh(name, mesh, seed=0)
    user = PoseEstimator.from_checkpoint()
    user.use_verifier(PoseVerifier(models))
    after = user.estimate(rgb, depth, K, masks, verify=False)  # the same masks, in order
    pts = embedded_model(moved).points
    user_pts = pts @ T_user[:3, :3].T + T_user[:3, 3]
    # the same place to the alignment of two samples of its surface: millimetres on average
    gap = np.linalg.norm(
        (user_pts @ after[moved].R.T + after[moved].t)
        - (pts @ before[moved].R.T + before[moved].t),
        axis=1,
    )
    assert gap.mean() < 0.002 and gap.max() < 0.006
    assert np.degrees(Rotation.from_matrix(after[moved].R @ before[moved].R.T).magnitude()) > 30
    assert user.frame_of(kept) is None
    np.testing.assert_allclose(after[kept].R, before[kept].R, atol=1e-9)
