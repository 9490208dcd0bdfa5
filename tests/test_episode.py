import mujoco
import numpy as np
import pytest

from grasp_demo.episodes.episode import Episode, EpisodeConfig
from grasp_demo.episodes.pose_sources import PoseResult
from grasp_demo.recording import read_recording
from scenes import build_scene

BOX = ("004_sugar_box",)


def _box_scene(robot="embedded", seed=1):
    """The sugar box standing upright in the middle of the workspace, at rest."""
    scene = build_scene("ycb_table", seed=seed, objects=BOX, robot=robot)
    obj = scene.objects[0]
    half_height = obj.model.extents[2] / 2
    yaw = np.radians(30)
    joint = scene.data.joint(obj.names.joint)
    joint.qpos[:] = [
        0.5,
        0.0,
        scene.table_top_z + half_height + 0.001,
        np.cos(yaw / 2),
        0,
        0,
        np.sin(yaw / 2),
    ]
    joint.qvel[:] = 0
    mujoco.mj_step(scene.model, scene.data, nstep=250)
    return scene


def test_a_pick_of_a_box_succeeds_with_oracle_poses(robot):
    ep = Episode(EpisodeConfig(target=BOX[0], robot=robot), scene=_box_scene(robot))
    (pick,) = ep.run().picks
    assert pick.outcome == "success", pick.reason
    assert pick.lift >= 0.10 and pick.pose_error == 0.0


class _Shifted:
    """The oracle's poses moved 15 cm sideways: what a badly wrong estimator would report (far
    enough that no grasp of the box planned there closes on it: 5 cm along its wide face still
    leaves some of them on the box)."""

    shift = (0.0, 0.15, 0.0)

    def __init__(self, inner):
        self.inner = inner

    def estimate(self, frame, masks):
        res = self.inner.estimate(frame, masks)
        moved = {}
        for k, T in res.poses.items():
            T = T.copy()
            T[:3, 3] += self.shift
            moved[k] = T
        return PoseResult(moved, res.skipped)


class _WrongOnce(_Shifted):
    """25 cm aside on the first perception only: a first attempt that closes on nothing, away
    from the box (which stays standing), then a good pose."""

    shift = (0.0, 0.25, 0.0)
    calls = 0

    def estimate(self, frame, masks):
        self.calls += 1
        return (
            super().estimate(frame, masks) if self.calls == 1 else self.inner.estimate(frame, masks)
        )


def test_a_wrong_pose_is_a_detected_failure_not_a_success():
    ep = Episode(EpisodeConfig(target=BOX[0], max_attempts=1), scene=_box_scene())
    ep.pose_source = _Shifted(ep.pose_source)
    (pick,) = ep.run().picks
    assert pick.outcome == "failed", pick  # the hand closed where the box was not
    assert pick.pose_error == pytest.approx(0.15, abs=1e-6)


def test_a_retry_follows_a_failed_first_attempt():
    ep = Episode(EpisodeConfig(target=BOX[0]), scene=_box_scene())
    ep.pose_source = _WrongOnce(ep.pose_source)
    result = ep.run()
    (pick,) = result.picks
    assert pick.first_attempt == "failed" and pick.outcome == "success", pick
    assert pick.attempts == 2 and pick.earlier[0].startswith("failed")
    # the candidate that failed is kept, and the retry planned another
    assert len(pick.earlier_grasps) == 1 and pick.earlier_grasps[0] not in (None, pick.grasp)
    assert pick.pose_error == 0.0  # the pose the successful attempt was planned from
    assert result.cleared == 1 and result.on_table == [BOX[0]]


def test_attempts_stop_at_the_limit_with_a_new_plan_each_time():
    ep = Episode(EpisodeConfig(target=BOX[0]), scene=_box_scene())
    ep.pose_source = _Shifted(ep.pose_source)
    plans = []
    pick = ep.pick

    def recorded(name, exclude=frozenset()):
        plans.append(set(exclude))
        return pick(name, exclude)

    ep.pick = recorded
    (result,) = ep.run().picks
    assert result.outcome == "failed" and result.attempts <= len(plans) <= 3  # grasps tried
    assert plans[0] == set()
    assert all(a < b for a, b in zip(plans, plans[1:], strict=False))  # each excludes more


def test_an_unreachable_object_is_reported_not_attempted_forever():
    scene = _box_scene()
    joint = scene.data.joint(scene.objects[0].names.joint)
    joint.qpos[:3] = [0.93, 0.0, scene.table_top_z + 0.1]  # in view, beyond the arm
    ep = Episode(EpisodeConfig(target=BOX[0]), scene=scene)
    (pick,) = ep.run().picks
    assert pick.outcome == "no grasp" and "reachable" in pick.reason
    assert pick.sim_seconds < 1.0  # no motion was tried


def test_a_recording_is_written_and_read_back(tmp_path):
    path = tmp_path / "episode.rrd"
    Episode(EpisodeConfig(target=BOX[0], record=path), scene=_box_scene()).run()
    rec = read_recording(path)
    for entity in (
        "/world/camera/image/rgb",
        "/world/camera/image/depth",
        "/world/camera/image/segmentation",
        f"/world/observed/{BOX[0]}",
        f"/world/estimates/{BOX[0]}",
        f"/world/grasps/{BOX[0]}/chosen",
        "/world/robot/hand",
        "/plots/gripper_opening",
        f"/plots/object_lift/{BOX[0]}",
        f"/world/objects/{BOX[0]}",
    ):
        assert entity in rec.entities, entity
    assert rec.frames("/world/robot/hand") > 100
    assert rec.frames("/world/robot/hand", "sim_time") == rec.frames("/world/robot/hand")
    assert rec.summary["picks"][0]["outcome"] == "success"


def test_viewer_without_a_display_is_refused_by_name(monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RuntimeError, match="needs a display"):
        Episode(EpisodeConfig(target=BOX[0], viewer=True), scene=_box_scene())


@pytest.mark.slow
def test_learned_masks_drive_a_whole_episode():
    # The shipped segmentation weights, on a full random scene: false detections of objects
    # that are not on the table must neither crash the episode nor become pick targets.
    from scenes import build_scene

    with build_scene("ycb_table", seed=1) as scene:
        on_table = {o.name for o in scene.render().objects}
    result = Episode(EpisodeConfig(seed=1, masks="learned")).run()
    # One record per object on the table, none for an object that is not there.
    assert sorted(p.object for p in result.picks) == sorted(on_table)
    assert any(p.outcome == "success" for p in result.picks)


@pytest.mark.slow
def test_shipped_pose_weights_drive_a_whole_episode():
    # What a robot has: learned masks, W-PoseNet with its refiner, ICP from the network's pose.
    result = Episode(EpisodeConfig(seed=2, masks="learned", pose_source="wposenet+icp")).run()
    assert any(p.outcome == "success" for p in result.picks)
    # Every attempted pick carries the error of the pose it was planned from.
    attempted = [p for p in result.picks if p.outcome in ("success", "failed")]
    assert attempted and all(p.pose_error is not None and p.pose_error > 0 for p in attempted)


def test_unknown_target_is_named():
    with pytest.raises(KeyError, match="004_sugar_box"):
        Episode(EpisodeConfig(target="025_mug"), scene=_box_scene())


def test_evaluation_statistics():
    from grasp_demo.evaluation.grasp_success import aggregate, markdown, wilson_interval

    lo, hi = wilson_interval(19, 20)
    assert lo == pytest.approx(0.7639, abs=1e-3) and hi == pytest.approx(0.9911, abs=1e-3)

    def pick(obj, outcome, first=None, error=0.0, attempts=1, earlier=()):
        return {
            "object": obj,
            "outcome": outcome,
            "first_attempt": first or outcome,
            "reason": "slipped" if outcome == "failed" else "",
            "pose_error": error,
            "attempts": attempts,
            "earlier": list(earlier),
        }

    episodes = [
        {
            "config": {"pose_source": "oracle"},
            "wall_seconds": 2.0,
            "picks": [
                pick("a", "success"),
                pick("a", "failed", error=0.01),
                # picked at its second attempt, the first stalled 7 mm short
                pick("a", "success", "failed", 0, 2, ["failed: the arm stalled 7 mm short"]),
                pick("b", "no grasp"),
            ],
        }
    ]
    r = aggregate(episodes)["oracle"]
    o = r["overall"]
    assert o["clearance"]["successes"] == 2 and o["clearance"]["n"] == 4  # 2 of 4 on the table
    assert o["attempted"] == 3 and o["no_grasp"] == 1
    assert o["first_attempt"]["successes"] == 1 and o["within_attempts"]["successes"] == 2
    assert o["per_attempt"]["successes"] == 2 and o["per_attempt"]["n"] == 4  # 1 + 1 + 2 made
    assert r["failed_attempts"] == {
        "a: failed: slipped": 1,
        "a: failed: the arm stalled N mm short": 1,
    }
    assert r["per_object"]["a"]["clearance"]["rate"] == pytest.approx(2 / 3)
    assert np.isclose(r["per_object"]["a"]["mean_pose_error_mm"], 10 / 3)
    assert "**50.0%**" in markdown({"oracle": r}, "t")  # the clearance, with its interval
