import json

import numpy as np
import pytest

from grasp_demo.planning.experience import (
    DEFAULT_PATH,
    ExperienceConfig,
    GraspExperience,
    ObjectExperience,
    grasp_digest,
    load_experience,
    trial_outcome,
    trials,
)
from grasp_demo.planning.grasps import GraspSet


def _set(k: int = 5) -> GraspSet:
    poses = np.tile(np.eye(4), (k, 1, 1))
    poses[:, 0, 3] = np.arange(k) * 0.01
    return GraspSet(poses, np.full(k, 0.03), np.linspace(1.0, 0.6, k))


def test_a_candidate_that_slipped_ranks_under_an_untried_one_and_one_that_held_over_it():
    o = ObjectExperience("d")
    for _ in range(3):
        o.add(0, held=False)
    for _ in range(5):
        o.add(1, held=True)
    o.add(2, held=True)
    # the object's 6 of 9 held, shrunk to the hand's 0.9; then (h + 4 base) / (n + 4)
    chance = o.chance(4, 0.9, ExperienceConfig(strength=4.0))
    base = (6 + 4 * 0.9) / (9 + 4)
    assert chance == pytest.approx(
        [(0 + 4 * base) / 7, (5 + 4 * base) / 9, (1 + 4 * base) / 5, base]
    )
    assert chance[0] < chance[3] < chance[2] < chance[1]


def test_outcomes_that_the_heap_decides_are_no_trial_of_the_candidate():
    assert trial_outcome("success", "lifted 14.6 cm") == "held"
    assert trial_outcome("failed", "the object slipped out of the hand") == "failed"
    assert trial_outcome("failed", "lifted only 3.1 cm") == "failed"
    assert trial_outcome("failed", "closing: the gripper closed on nothing") == "failed"
    assert trial_outcome("failed", "sealing: no seal: 40% of the cup's rim on the object") == (
        "failed"
    )
    assert trial_outcome("failed", "to the grasp: the arm stalled 4 mm from its target") is None
    assert trial_outcome("failed", "lifted two objects (with 025_mug)") is None
    assert trial_outcome("no grasp", "no collision-free grasp") is None


def _pick(**kw):
    pick = {
        "object": "037_scissors",
        "hand": "franka",
        "outcome": "success",
        "reason": "lifted 14.9 cm",
        "grasp": 411,
        "earlier": [],
        "earlier_grasps": [],
    }
    pick.update(kw)
    return pick


def test_trials_are_read_from_every_attempt_of_the_simulators_poses_only():
    episodes = [
        {
            "config": {"pose_source": "oracle"},
            "picks": [
                _pick(
                    earlier=[
                        "franka: failed: the object slipped out of the hand",  # a tool change
                        "failed: to the grasp: the arm stalled 5 mm from its target",  # a retry
                        "franka: no grasp: no collision-free grasp",
                    ],
                    earlier_grasps=[80, 7, None],
                    hand="suction",
                    grasp=3,
                ),
                _pick(object="025_mug", earlier=["failed: lifted only 2.0 cm"], earlier_grasps=[9]),
            ],
        },
        {"config": {"pose_source": "wposenet+verify"}, "picks": [_pick(grasp=1)]},
    ]
    got = [(t.hand, t.name, t.candidate, t.held) for t in trials(episodes)]
    assert got == [
        ("franka", "037_scissors", 80, False),
        ("suction", "037_scissors", 3, True),
        ("franka", "025_mug", 9, False),
        ("franka", "025_mug", 411, True),
    ]


def test_experience_applies_only_to_the_very_candidate_set_it_was_gathered_on(tmp_path):
    grasps = _set()
    e = GraspExperience()
    e.add("franka", "obj", grasp_digest(grasps), 0, held=False)
    weighed = e.weigh("franka", "obj", grasps)
    # one failure of one: the untried still rank above it, by their scores
    assert weighed.held is not None and 0 < weighed.held[0] < weighed.held[1]
    assert np.all(weighed.held[1:] == weighed.held[1])
    assert e.weigh("suction", "obj", grasps).held is None
    assert e.weigh("franka", "other", grasps).held is None
    moved = GraspSet(grasps.poses + 0.001, grasps.widths, grasps.scores)
    assert e.weigh("franka", "obj", moved).held is None
    with pytest.raises(ValueError, match="two different candidate sets"):
        e.add("franka", "obj", grasp_digest(moved), 1, held=True)
    # the file round trip keeps every count
    path = tmp_path / "exp.json"
    e.save(path)
    back = load_experience(path)
    assert back.of("franka", "obj").failed == {0: 1}
    assert np.allclose(back.weigh("franka", "obj", grasps).held, weighed.held)
    data = json.loads(path.read_text())
    data["format"] = 99
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match="build it again"):
        load_experience(path)
    with pytest.raises(FileNotFoundError, match="python -m grasp_demo.experience"):
        load_experience(tmp_path / "missing.json")
    assert load_experience("none").hands == {}


def test_the_planner_takes_the_next_candidate_where_the_best_one_slipped_before(resting_scene):
    from grasp_demo.hands import FrankaHand
    from grasp_demo.planning.planner import GraspPlanner

    scene = resting_scene("franka", "061_foam_brick", [1.0, 0, 0, 0])
    model = scene.objects[0].model
    hand = FrankaHand()
    planner = GraspPlanner(scene.model, scene.table_top_z, hand=hand)
    grasps = hand.grasps(model)
    pose, q = scene.object_pose("061_foam_brick"), scene.data.qpos.copy()

    def plan(g):
        p, why = planner.plan(g, pose, [], q, obj=model)
        assert p is not None, why
        return p.index

    first = plan(grasps)
    e = GraspExperience()
    for _ in range(6):
        e.add("franka", model.name, grasp_digest(grasps), first, held=False)
        e.add("franka", model.name, grasp_digest(grasps), first + 1, held=True)
    assert plan(e.weigh("franka", model.name, grasps)) != first
    # evidence for it keeps it first
    e = GraspExperience()
    e.add("franka", model.name, grasp_digest(grasps), first, held=True)
    assert plan(e.weigh("franka", model.name, grasps)) == first


def test_the_shipped_experience_indexes_todays_candidate_sets():
    """A change to the candidates' sampling leaves the shipped trials indexing another set:
    gather them again (docs/clutter.md, "Grasps that slipped before")."""
    from grasp_demo.hands import make_hand
    from scenes.objects.object_set import ObjectSet

    shipped = load_experience(DEFAULT_PATH)
    objects = ObjectSet.load(None)
    assert shipped.hands, "the shipped experience is empty"
    for hand, known in shipped.hands.items():
        h = make_hand(hand)
        for name, o in known.items():
            assert o.digest == grasp_digest(h.grasps(objects.get(name))), (hand, name)
