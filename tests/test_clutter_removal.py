"""The clutter-removal protocol in physics: its stop rules, an object under another left
alone, and a knocked-off object counted against the pick that knocked it."""

import dataclasses

import mujoco
import numpy as np

from grasp_demo.episodes import clutter_removal
from grasp_demo.episodes.episode import Episode, EpisodeConfig
from grasp_demo.episodes.records import PickRecord
from scenes import build_scene

ORACLE = {"pose_source": "oracle", "masks": "oracle", "placement": "pile"}


def _episode(objects, seed=0, **options) -> Episode:
    cfg = EpisodeConfig(**ORACLE, n_objects=len(objects), **options)
    scene = build_scene("ycb_table", seed=seed, objects=objects, placement="pile")
    return Episode(cfg, scene=scene)


def test_a_small_pile_is_cleared_until_the_table_looks_clear():
    result = _episode(("005_tomato_soup_can", "061_foam_brick")).run()
    assert result.stopped == ["franka: " + clutter_removal.CLEAR]
    assert [p.outcome for p in result.picks] == ["success", "success"]
    assert sorted(p.turn for p in result.picks) == [1, 2]


def test_two_failed_grasps_in_a_row_end_the_episode():
    """A lift the hand cannot make (2 m) fails every attempt, in physics: the second ends it."""
    ep = _episode(("005_tomato_soup_can", "061_foam_brick", "010_potted_meat_can"))
    ep.cfg = dataclasses.replace(ep.cfg, success_height=2.0)
    result = ep.run()
    assert result.stopped == ["franka: " + clutter_removal.TWO_FAILED]
    attempts = sum(p.attempts for p in result.picks if p.outcome == "failed")
    assert attempts == 2
    assert all("lifted only" in p.reason for p in result.picks if p.outcome == "failed")
    # the others were seen, and waited for a turn that did not come
    assert {p.outcome for p in result.picks} == {"failed", clutter_removal.NOT_ATTEMPTED}


def test_a_pile_without_a_plan_ends_at_once():
    """The hand has no grasp on either (the can is wider than its opening, the block too)."""
    result = _episode(("002_master_chef_can", "036_wood_block")).run()
    assert result.stopped == ["franka: " + clutter_removal.NO_PLAN]
    assert {p.outcome for p in result.picks} == {"no grasp"}
    assert all(p.turn is None for p in result.picks)


def test_an_object_in_a_bowl_keeps_the_bowl_on_the_table_until_it_is_taken():
    """The Franka hand has no grasp on the master chef can (wider than its opening), standing in
    the bowl: lifted, the bowl would carry it, so the bowl is not a target either."""
    ep = _episode(("024_bowl", "002_master_chef_can"), hand="franka")
    data, top = ep.scene.data, ep.scene.table_top_z
    for name, z in (("024_bowl", 0.03), ("002_master_chef_can", 0.10)):
        joint = data.joint(ep.scene.object(name).names.joint)
        joint.qpos[:], joint.qvel[:] = [0.5, 0.0, top + z, 1, 0, 0, 0], 0.0
    mujoco.mj_step(ep.scene.model, data, nstep=1500)  # the can settles upright in the bowl
    can, bowl = (ep.scene.object_pose(k)[:3, 3] for k in ("002_master_chef_can", "024_bowl"))
    assert np.linalg.norm(can[:2] - bowl[:2]) < 0.03 and can[2] > bowl[2]
    result = ep.run()
    assert result.stopped == ["franka: " + clutter_removal.ONLY_UNDER]
    picks = {p.object: p for p in result.picks}
    assert picks["024_bowl"].outcome == clutter_removal.NOT_ATTEMPTED
    assert picks["002_master_chef_can"].outcome == "no grasp"


def test_a_knocked_off_object_counts_against_its_pick():
    ep = _episode(("005_tomato_soup_can", "061_foam_brick"))
    before = clutter_removal._state(ep)
    assert set(before.values()) == {"reach"}
    # the brick lands on the floor beside the table, as a pick that knocked it would leave it
    joint = ep.scene.data.joint(ep.scene.object("061_foam_brick").names.joint)
    joint.qpos[:3] = [0.3, -0.8, 0.05]
    mujoco.mj_forward(ep.scene.model, ep.scene.data)
    record = PickRecord("005_tomato_soup_can", "success", "lifted 15.0 cm", hand="franka")
    records: dict = {}
    clutter_removal._score_displacement(ep, record, before, records)
    assert record.knocked_off == ["061_foam_brick"]
    assert records["061_foam_brick"].outcome == clutter_removal.LEFT
    assert "by the pick of 005_tomato_soup_can" in records["061_foam_brick"].reason
    assert clutter_removal._state(ep)["061_foam_brick"] == "off"
    np.testing.assert_allclose(ep.scene.object_pose("061_foam_brick")[:3, 3], [0.3, -0.8, 0.05])


def test_the_recording_shows_each_removal_in_order_and_what_was_hidden(tmp_path):
    path = tmp_path / "pile.rrd"
    objects = ("005_tomato_soup_can", "061_foam_brick")
    ep = _episode(objects, record=path)
    ep.run()
    from grasp_demo.recording import read_recording

    rec = read_recording(path)
    for name in objects:
        for part in ("seen", "hidden"):
            assert f"/world/estimates/{name}/{part}" in rec.entities, (name, part)
    turns = sorted((p["turn"], p["object"]) for p in rec.summary["picks"])
    assert [t for t, _ in turns] == [1, 2]
    assert rec.summary["stopped"] == ["franka: " + clutter_removal.CLEAR]


def test_an_estimate_is_split_into_what_the_camera_saw_and_what_it_did_not():
    from grasp_demo.recording.recorder import seen_and_hidden

    with build_scene("ycb_table", seed=3, placement="pile") as s:
        frame = s.render(amodal=True)
        for gt in frame.objects:
            model = s.object(gt.name).model
            seen, hidden = seen_and_hidden(model.points, gt.model_to_world, frame)
            assert len(seen) + len(hidden) > 0
            if gt.visib_fract == 0.0:  # buried: nothing of it is seen
                assert len(seen) == 0, gt.name
            if gt.invisib_surface == 0.0 and gt.visib_fract > 0.99:  # on top: its face is seen
                assert len(seen) > 0.2 * (len(seen) + len(hidden)), gt.name


class _Misnamed:
    """The renderer's masks, but the first object's region named after the second once that
    one is in the bin: the two clamps' mix-up the segmentation network makes in piles."""

    def __init__(self, inner, episode, seen: str, named: str):
        self.inner, self.episode, self.seen, self.named = inner, episode, seen, named
        self.kind = inner.kind

    def __call__(self, frame):
        found, unseen = self.inner(frame)
        if self.named in self.episode._binned and self.seen in found:
            found[self.named] = found.pop(self.seen)
        return found, unseen


def test_an_object_in_the_bin_is_no_target_when_a_neighbour_is_taken_for_it():
    ep = _episode(("051_large_clamp", "052_extra_large_clamp"))
    ep.masks = _Misnamed(ep.masks, ep, "051_large_clamp", "052_extra_large_clamp")
    ep.put_in_bin("052_extra_large_clamp")
    view = ep.view()
    assert "052_extra_large_clamp" not in view.result.poses  # no target ...
    assert "052_extra_large_clamp" in view.observed  # ... but what it covers is in the way
    assert "051_large_clamp" not in view.observed  # (its own name was taken from it)
