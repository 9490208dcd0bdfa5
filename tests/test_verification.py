"""Pose verification on rendered scenes: the image tells look-alike poses apart, occluded parts do
not count against a pose, missing depth is missing, and a texture-less can is ambiguous."""

from dataclasses import replace

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from perception.geometry import metrics
from perception.verification.appearance import TexturedModel
from perception.verification.multiview import View, _polished_together
from perception.verification.score import Observation, Score, ScoreConfig, score
from perception.verification.symmetries import near_symmetries, principal_axes
from perception.verification.verifier import Hypothesis, ModelVerifier, VerifierConfig
from scenes import build_scene


@pytest.fixture(scope="module")
def table():
    """seed 3: a cracker box, a tomato soup can, a mug, a mustard bottle, a foam brick."""
    with build_scene("ycb_table", seed=3) as scene:
        frame = scene.render()
        models = {o.name: scene.object(o.name).model for o in frame.objects}
    return frame, models


def _textured(models, name):
    m = models[name]
    return TexturedModel.from_mesh(name, m.trimesh(), symmetric=m.info.symmetric)


def _truth(frame, name):
    gt = next(o for o in frame.objects if o.name == name)
    return gt, gt.model_to_camera[:3, :3], gt.model_to_camera[:3, 3]


def test_a_box_turned_half_way_about_its_vertical_axis_scores_worse(table):
    frame, models = table
    model = _textured(models, "003_cracker_box")
    gt, R, t = _truth(frame, "003_cracker_box")
    obs = Observation.from_frame(frame.rgb, frame.depth, gt.mask_visible, frame.K)
    # The box's half turn about the world's vertical through its centre: the same depth image.
    up = frame.camera_to_world[:3, :3].T @ np.array([0.0, 0.0, 1.0])
    turn = Rotation.from_rotvec(np.pi * up).as_matrix()
    c = R @ model.centroid + t
    R2, t2 = turn @ R, turn @ (t - c) + c
    assert metrics.add(R2, t2, R, t, model.points) > 0.05  # a different pose
    true, turned = score(model, obs, R, t, ScoreConfig()), score(model, obs, R2, t2, ScoreConfig())
    assert true.colour > turned.colour + 0.3
    assert true.total > turned.total


@pytest.mark.slow
def test_an_occluded_part_does_not_count_against_the_pose(table):
    frame, models = table
    model = _textured(models, "025_mug")
    gt, R, t = _truth(frame, "025_mug")
    mask = gt.mask_visible.copy()
    depth = frame.depth.copy()
    # An occluder in front of the left half of the mug: nearer depth, and not the mug's mask.
    cols = np.nonzero(mask.any(axis=0))[0]
    cover = np.zeros_like(mask)
    cover[:, cols[0] : (cols[0] + cols[-1]) // 2] = True
    cover &= mask
    depth[cover] -= 0.1
    mask &= ~cover
    cfg = ScoreConfig()
    full = score(
        model,
        Observation.from_frame(frame.rgb, frame.depth, gt.mask_visible, frame.K),
        R,
        t,
        ScoreConfig(),
    )
    half = score(
        model, Observation.from_frame(frame.rgb, depth, mask, frame.K), R, t, ScoreConfig()
    )
    assert half.silhouette > full.silhouette - 0.05 and half.colour > 0.5
    # And the true pose still beats the mug turned half way about its axis, seen the same way.
    axis = R @ np.array([0.0, 0.0, 1.0])
    turn = Rotation.from_rotvec(np.pi * axis).as_matrix()
    c = R @ model.centroid + t
    turned = score(
        model,
        Observation.from_frame(frame.rgb, depth, mask, frame.K),
        turn @ R,
        turn @ (t - c) + c,
        cfg,
    )
    assert half.total > turned.total
    # Were that half not hidden but missing (the table seen far behind), it would count.
    gone = frame.depth.copy()
    gone[cover] += 0.3
    missing = score(model, Observation.from_frame(frame.rgb, gone, mask, frame.K), R, t, cfg)
    assert missing.silhouette < half.silhouette - 0.2


@pytest.mark.slow
def test_nan_and_infinite_depth_are_missing_not_a_nan_pose(table):
    frame, models = table
    verifier = ModelVerifier(_textured(models, "006_mustard_bottle"))
    gt, R, t = _truth(frame, "006_mustard_bottle")
    depth = frame.depth.copy()
    ys, xs = np.nonzero(gt.mask_visible)
    depth[ys[::7], xs[::7]] = np.nan
    depth[ys[3::7], xs[3::7]] = np.inf
    obs = Observation.from_frame(frame.rgb, depth, gt.mask_visible, frame.K)
    assert np.isfinite(obs.points).all()
    v = verifier.verify(obs, [])
    assert np.isfinite(v.R).all() and np.isfinite(v.t).all()
    assert metrics.add(v.R, v.t, R, t, verifier.model.points) < 0.01


@pytest.mark.slow
def test_the_estimator_gives_no_nan_pose_for_nan_or_infinite_depth(table):
    from perception.estimator import PoseEstimator

    frame, _ = table
    gt, _, _ = _truth(frame, "006_mustard_bottle")
    depth = frame.depth.copy()
    ys, xs = np.nonzero(gt.mask_visible)
    depth[ys[::5], xs[::5]] = np.inf
    depth[ys[2::5], xs[2::5]] = np.nan
    est = PoseEstimator.from_checkpoint()
    for verify in (False, True):
        pose = est.estimate(frame.rgb, depth, frame.K, {gt.name: gt.mask_visible}, verify=verify)
        assert np.isfinite(pose[gt.name].R).all() and np.isfinite(pose[gt.name].t).all()


@pytest.mark.slow
def test_a_textureless_can_is_ambiguous_and_the_textured_one_is_found(table):
    frame, models = table
    textured = _textured(models, "005_tomato_soup_can")
    plain = replace(textured, colours=np.full_like(textured.colours, 0.6))
    gt, R, t = _truth(frame, "005_tomato_soup_can")
    obs = Observation.from_frame(frame.rgb, frame.depth, gt.mask_visible, frame.K)
    v = ModelVerifier(plain).verify(obs, [])
    assert not plain.textured and not v.confident
    # Its geometry still fits: the pose is right up to the turn about the can's axis.
    assert metrics.adds(v.R, v.t, R, t, plain.points) < 0.005


def test_near_symmetries_of_a_box_and_a_can(table):
    _, models = table
    box = _textured(models, "003_cracker_box")
    can = _textured(models, "005_tomato_soup_can")
    box_turns = near_symmetries(box.points, box.surface)
    can_turns = near_symmetries(can.points, can.surface)
    # A box: its three half turns. A can: every 15-degree step about its axis (23), and the
    # half turns that swap its ends.
    assert len(box_turns) == 3
    assert all(np.allclose(T[:3, :3] @ T[:3, :3], np.eye(3), atol=1e-9) for T in box_turns)
    assert len(can_turns) >= 23


def test_principal_axes_are_a_right_handed_frame():
    rng = np.random.default_rng(0)
    for _ in range(20):
        cloud = rng.normal(size=(200, 3)) * rng.uniform(0.01, 0.1, size=3)
        axes = principal_axes(cloud)
        assert np.allclose(axes @ axes.T, np.eye(3), atol=1e-9)
        assert np.linalg.det(axes) == pytest.approx(1.0)


def test_every_hypothesis_of_a_symmetric_box_is_a_rotation_not_a_mirror_image(table):
    # A mirror image of the foam brick fits its depth and its plain colour as well as the
    # brick does: a left-handed start would survive ICP and reach the grasp planner.
    frame, models = table
    verifier = ModelVerifier(_textured(models, "061_foam_brick"))
    gt, _, _ = _truth(frame, "061_foam_brick")
    obs = Observation.from_frame(frame.rgb, frame.depth, gt.mask_visible, frame.K)
    v = verifier.verify(obs, [])
    dets = [np.linalg.det(h.R) for h in v.hypotheses] + [np.linalg.det(v.R)]
    assert np.allclose(dets, 1.0, atol=1e-6)


def test_hypotheses_scored_together_score_as_they_do_one_by_one(table):
    from perception.verification.score import score_many

    frame, models = table
    model = _textured(models, "025_mug")
    gt, R, t = _truth(frame, "025_mug")
    obs = Observation.from_frame(frame.rgb, frame.depth, gt.mask_visible, frame.K)
    rng = np.random.default_rng(0)
    Rs = np.stack([R] + [Rotation.random(random_state=rng).as_matrix() @ R for _ in range(9)])
    ts = np.stack([t + rng.normal(0, 0.01, 3) for _ in range(10)])
    one_by_one = [score(model, obs, a, b, ScoreConfig()) for a, b in zip(Rs, ts, strict=True)]
    together = score_many(model, obs, Rs, ts, ScoreConfig())
    for a, b in zip(one_by_one, together, strict=True):
        for field in ("total", "colour", "fine", "silhouette", "fitness"):
            assert getattr(b, field) == pytest.approx(getattr(a, field), abs=1e-5)
    assert together[0].total == max(s.total for s in together)  # the true pose wins


@pytest.mark.parametrize("name", ["061_foam_brick", "003_cracker_box", "025_mug"])
def test_the_margin_is_measured_to_the_best_hypothesis_that_is_another_pose(table, name):
    # Against every hypothesis's distance measured (ADD, or ADD-S for the symmetric brick): the
    # verdict measures only the best few, ADD-S only where ADD is far.
    frame, models = table
    verifier = ModelVerifier(_textured(models, name))
    gt, R, t = _truth(frame, name)
    obs = Observation.from_frame(frame.rgb, frame.depth, gt.mask_visible, frame.K)
    v = verifier.verify(obs, [(R, t)])
    best, rest = v.hypotheses[0], v.hypotheses[1:]
    pts = verifier._metric_points
    Rs, ts = np.stack([h.R for h in rest]), np.stack([h.t for h in rest])
    if verifier.model.symmetric:
        dist = metrics.adds_many(best.R, best.t, Rs, ts, pts)
    else:
        dist = np.array([metrics.add(h.R, h.t, best.R, best.t, pts) for h in rest])
    far = dist > verifier.cfg.distinct
    assert far.sum() < len(rest)  # the polished starts agree with the best
    others = [h.score.total for h, f in zip(rest, far, strict=True) if f]
    expected = best.score.total - max(others) if others else float("inf")
    assert v.margin == pytest.approx(expected, abs=1e-12)
    assert verifier.verdict(best, rest[::-1]).margin == pytest.approx(expected, abs=1e-12)
    lone = verifier.verdict(best, [h for h, f in zip(rest, far, strict=True) if not f])
    assert lone.margin == float("inf")


def test_a_symmetric_objects_half_turn_is_the_same_pose_for_the_margin(table):
    # The brick turned half way about its long axis is far in ADD and the same pose in ADD-S:
    # the margin is to the pose beside it. The cracker box is not treated as symmetric: there
    # the same turn is another pose.
    frame, models = table
    for name, symmetric in (("061_foam_brick", True), ("003_cracker_box", False)):
        verifier = ModelVerifier(_textured(models, name))
        _, R, t = _truth(frame, name)
        axes = principal_axes(verifier.model.surface)
        c = R @ verifier.model.centroid + t
        # A half turn about the model's long axis, about its centroid.
        long = R @ axes[:, np.argmax(np.ptp(verifier.model.points @ axes, axis=0))]
        turn = Rotation.from_rotvec(np.pi * long).as_matrix()
        turned = (turn @ R, turn @ (t - c) + c)
        beside = (R, t + np.array([0.05, 0.0, 0.0]))
        at = {"true": (R, t), "turned": turned, "beside": beside}
        scores = {"true": 2.0, "turned": 1.9, "beside": 1.2}
        hyp = {k: Hypothesis(*at[k], Score(scores[k], 0.0, 1.0, 1.0), "start") for k in scores}
        assert metrics.add(*turned, R, t, verifier.model.points) > 0.02
        v = verifier.verdict(hyp["true"], [hyp["beside"], hyp["turned"]])
        assert v.margin == pytest.approx(0.8 if symmetric else 0.1)


def test_a_mask_on_another_object_is_not_explained_and_never_confident(table):
    """The cracker box's model under the mug's mask (a learned mask on the wrong object) fits
    some pose, but not the mask: reported, not trusted; under its own mask it explains it."""
    frame, models = table
    model = ModelVerifier(_textured(models, "003_cracker_box"))
    mug, _, _ = _truth(frame, "025_mug")
    box, _, _ = _truth(frame, "003_cracker_box")
    wrong = model.verify(
        Observation.from_frame(frame.rgb, frame.depth, mug.mask_visible, frame.K), []
    )
    right = model.verify(
        Observation.from_frame(frame.rgb, frame.depth, box.mask_visible, frame.K), []
    )
    assert not wrong.explains and not wrong.confident
    assert right.explains


def test_a_pose_that_does_not_explain_its_mask_gets_the_wider_search(table):
    """Where the best pose does not explain the mask, every coarse start is kept and given more
    steps, and the better of the two searches stands; where it does, nothing more runs."""
    frame, models = table
    model = _textured(models, "003_cracker_box")
    mug, _, _ = _truth(frame, "025_mug")
    box, _, _ = _truth(frame, "003_cracker_box")
    wrong = Observation.from_frame(frame.rgb, frame.depth, mug.mask_visible, frame.K)
    cfg = VerifierConfig()
    verifier = ModelVerifier(model, cfg)
    narrow = ModelVerifier(model, replace(cfg, wide=False)).verify(wrong, [])
    wide = verifier.verify(wrong, [])
    assert not narrow.explains and not narrow.widened
    assert wide.score >= narrow.score and not wide.confident
    assert wide.widened == (wide.score > narrow.score)
    coarse = [h for h in verifier.hypotheses(wrong, [], wide=True) if h.origin == "coarse"]
    assert len(coarse) == cfg.wide_keep > cfg.coarse_keep
    right = verifier.verify(
        Observation.from_frame(frame.rgb, frame.depth, box.mask_visible, frame.K), []
    )
    assert right.explains and not right.widened


def test_poses_polished_on_the_views_together_come_back_to_the_truth(table):
    frame, models = table
    verifier = ModelVerifier(_textured(models, "003_cracker_box"))
    gt, _, _ = _truth(frame, "003_cracker_box")
    obs = Observation.from_frame(frame.rgb, frame.depth, gt.mask_visible, frame.K)
    view = View(obs, frame.camera_to_world)
    truth = frame.camera_to_world @ gt.model_to_camera  # model to world
    off = truth.copy()
    off[:3, 3] += [0.008, -0.006, 0.004]
    pts = verifier.model.points

    def error(T):
        return metrics.add(T[:3, :3], T[:3, 3], truth[:3, :3], truth[:3, 3], pts)

    assert error(off) > 0.01
    (polished,) = _polished_together(verifier, [view, view], [off])
    assert error(polished) < 0.003  # the views' points, in the world frame, pull it back
    assert _polished_together(verifier, [view], [off]) == []  # one view: its own polish only


def test_the_last_frames_verification_is_kept_where_the_object_has_not_moved(table):
    frame, models = table
    verifier = ModelVerifier(_textured(models, "003_cracker_box"))
    box, _, _ = _truth(frame, "003_cracker_box")
    mug, _, _ = _truth(frame, "025_mug")
    obs = Observation.from_frame(frame.rgb, frame.depth, box.mask_visible, frame.K)
    full = verifier.verify(obs, [])
    again = verifier.verify(obs, [], prior=full)
    assert again.from_prior and not full.from_prior
    pts = verifier.model.points
    assert metrics.add(again.R, again.t, full.R, full.t, pts) < 0.002
    assert again.confident == full.confident and again.explains
    assert again.score == pytest.approx(full.score, abs=0.05)
    # Its rivals come along, so an ambiguous pose stays ambiguous: the margin is the prior's.
    assert again.margin == pytest.approx(full.margin, abs=0.05) or full.margin == again.margin
    # A prior elsewhere (the box's model fitted under the mug's mask): the object looks moved,
    # and the full search runs.
    elsewhere = verifier.verify(
        Observation.from_frame(frame.rgb, frame.depth, mug.mask_visible, frame.K), []
    )
    searched = verifier.verify(obs, [], prior=elsewhere)
    assert not searched.from_prior
    assert metrics.add(searched.R, searched.t, full.R, full.t, pts) < 1e-9
    # An ambiguous prior gets the full search again, and so does an object that looks changed
    # (half its mask gone: a neighbour moved in front of it).
    assert not verifier.verify(obs, [], prior=replace(full, confident=False)).from_prior
    half = box.mask_visible.copy()
    rows = np.flatnonzero(half.any(axis=1))
    half[rows[len(rows) // 2] :] = False
    cut = Observation.from_frame(frame.rgb, frame.depth, half, frame.K)
    assert not verifier.verify(cut, [], prior=full).from_prior


def test_the_networks_pose_is_searched_first_and_the_full_search_runs_where_it_is_unsure(table):
    frame, models = table
    model = _textured(models, "003_cracker_box")
    gt, R, t = _truth(frame, "003_cracker_box")
    obs = Observation.from_frame(frame.rgb, frame.depth, gt.mask_visible, frame.K)
    loose = VerifierConfig(network_first=True, network_margin=0.3)
    strict = VerifierConfig(network_first=True)  # the margin the validation split asks for
    full = ModelVerifier(model).verify(obs, [(R, t)])  # the default: the full search
    assert not full.from_network and any(h.origin == "coarse" for h in full.hypotheses)
    assert 0.3 < full.margin < strict.network_margin
    first = ModelVerifier(model, loose).verify(obs, [(R, t)])
    assert first.from_network and first.confident and first.margin < float("inf")
    assert {h.origin for h in first.hypotheses} <= {"start", "symmetry"}
    assert metrics.add(first.R, first.t, full.R, full.t, model.points) < 0.002
    # The box's margin stands at 0.3 but not at 1.0: there the full search runs.
    again = ModelVerifier(model, strict).verify(obs, [(R, t)])
    assert not again.from_network and any(h.origin == "coarse" for h in again.hypotheses)
    # Without twins the network's pose has no other pose to measure its margin against.
    lone = ModelVerifier(model, replace(loose, twins=0)).verify(obs, [(R, t)])
    assert not lone.from_network and any(h.origin == "coarse" for h in lone.hypotheses)
    # Without a start (ICP alone) there is nothing to search from first.
    assert not ModelVerifier(model, loose).verify(obs, []).from_network
    # The soup can's turns about its axis score alike: not confident from its pose, so the full
    # search runs.
    can = _textured(models, "005_tomato_soup_can")
    gt, R, t = _truth(frame, "005_tomato_soup_can")
    obs = Observation.from_frame(frame.rgb, frame.depth, gt.mask_visible, frame.K)
    v = ModelVerifier(can, loose).verify(obs, [(R, t)])
    assert not v.from_network and any(h.origin == "coarse" for h in v.hypotheses)
