import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from grasp_demo.episodes import second_look
from grasp_demo.episodes.episode import Episode, EpisodeConfig
from grasp_demo.episodes.second_look import SecondLookConfig, candidate_views, disagreement
from grasp_demo.planning import ambiguity
from perception.verification.models import textured
from scenes import ObjectSet
from scenes.robot import names

# Seed 1's master chef can: from the fixed camera, 46 poses of the can stay in the running (its
# print is what tells its turns apart, and too little of it is in view).
SEED, TARGET = 1, "002_master_chef_can"


def test_candidate_views_ring_the_object_and_look_at_it():
    cfg = SecondLookConfig()
    centre = np.array([0.5, 0.1, 0.8])
    views = candidate_views(centre, cfg)
    assert len(views) == 2 * len(cfg.elevations_deg) * cfg.azimuths
    for T in views:
        to_centre = centre - T[:3, 3]
        assert np.linalg.norm(to_centre) == pytest.approx(cfg.distance)
        assert np.allclose(T[:3, 2], to_centre / cfg.distance)  # OpenCV z: the optical axis
        assert np.allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-9)
        assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
        assert T[2, 3] > centre[2]  # from above


def test_poses_that_look_alike_from_everywhere_disagree_nowhere_and_a_turned_mug_does():
    mug = textured(ObjectSet.load().get("025_mug"))
    pose = np.eye(4)
    pose[:3, 3] = [0.5, 0.0, 0.8]
    turned = pose.copy()
    turned[:3, :3] = Rotation.from_euler("z", 90, degrees=True).as_matrix()
    intr = second_look.SecondLookConfig()
    views = candidate_views(pose[:3, 3], intr)
    K = np.array([[48.0, 0, 40], [0, 48.0, 30], [0, 0, 1]])
    same = [disagreement(mug, [pose, pose.copy()], v, K, (60, 80), 0.01) for v in views]
    apart = [disagreement(mug, [pose, turned], v, K, (60, 80), 0.01) for v in views]
    assert max(same) == 0.0
    assert max(apart) > 0.2  # the handle: somewhere it shows where it is


@pytest.fixture(scope="module")
def ambiguous():
    """The episode and its first perception of the target, ambiguous from the fixed camera."""
    cfg = EpisodeConfig(seed=SEED, pose_source="wposenet+verify", masks="oracle", second_look=True)
    ep = Episode(cfg)
    frame = ep.scene.render()
    _, result, _ = ep._perceive(frame)
    assert result.confident[TARGET] is False
    return ep, frame, result


@pytest.mark.slow
def test_the_view_chosen_is_reachable_and_clear_of_the_table_and_the_objects(ambiguous):
    ep, frame, result = ambiguous
    obj = ep.scene.object(TARGET)
    rivals = ambiguity.rivals(
        result.verification[TARGET], frame.camera_to_world, obj.model.points, ep.cfg.ambiguity
    )
    poses = [result.poses[TARGET], *rivals]
    placed = [(ep.scene.object(k).names.body, T) for k, T in result.poses.items()]
    model = ep.pose_source.verifier.model(TARGET).model
    intrinsics = ep.scene.intrinsics_of(names.HAND_CAMERA)
    camera_to_tcp = np.linalg.inv(ep.scene.camera_pose(names.HAND_CAMERA)) @ ep.ctl.tcp_pose()

    def choose(taken=()):
        reach = lambda cam: ep._reach_view(cam @ camera_to_tcp, placed)  # noqa: E731
        return second_look.choose_view(model, poses, intrinsics, reach, ep.cfg.look, taken)

    view = choose()
    assert view is not None and view.disagreement >= ep.cfg.look.min_disagreement
    assert ep.planner.clear_of_table(view.q)
    assert ep.planner.clear_of_objects(view.q, ep.planner.hand_geoms, placed)
    # at that configuration the hand camera is where the view wants it
    data = mujoco.MjData(ep.scene.model)
    data.qpos[:] = view.q
    mujoco.mj_forward(ep.scene.model, data)  # kinematics, then the cameras
    cam = data.cam(names.HAND_CAMERA)
    assert np.linalg.norm(cam.xpos - view.camera_to_world[:3, 3]) < 0.005
    forward = -cam.xmat.reshape(3, 3)[:, 2]  # MuJoCo's camera looks along its -z
    assert forward @ view.camera_to_world[:3, 2] > np.cos(np.radians(2))
    # A further look takes another view than the one taken, not the same again.
    again = choose(taken=[view.camera_to_world])
    assert again is not None and again.disagreement <= view.disagreement
    apart = np.linalg.norm(again.camera_to_world[:3, 3] - view.camera_to_world[:3, 3])
    assert apart > ep.cfg.look.apart


@pytest.mark.slow
def test_a_second_view_removes_the_rivals_the_first_could_not_tell_apart(ambiguous):
    ep, frame, result = ambiguous
    record = ep.pick(TARGET)
    assert record.rivals_before_look > 1 and record.look.startswith("looked from a view")
    assert record.rivals == 0 and record.confident is True
    assert record.views == 2  # the fixed camera's and the hand camera's
    assert record.pose_error < 0.01  # the one left is the right pose
    assert 0 < record.look_seconds < 10
