"""What an evaluation's worker keeps between episodes changes no episode's result."""

from __future__ import annotations

import pytest

from grasp_demo.episodes.episode import Episode, EpisodeConfig
from grasp_demo.episodes.resources import Resources

pytestmark = pytest.mark.slow


def _simulated(result) -> list[dict]:
    return [{k: v for k, v in p.items() if k != "seconds"} for p in result.summary()["picks"]]


def test_an_episode_after_another_in_the_same_worker_is_the_episode_alone():
    cfg = EpisodeConfig(seed=12, n_objects=1, masks="oracle", pose_source="icp+verify")
    kept = Resources()
    Episode(
        EpisodeConfig(seed=11, n_objects=1, masks="oracle", pose_source="icp+verify"),
        resources=kept,
    ).run()
    verifier = kept.verifier(None)
    after = Episode(cfg, resources=kept).run()
    assert kept.verifier(None) is verifier  # kept, not made again
    alone = Episode(cfg).run()
    assert _simulated(after) == _simulated(alone)
