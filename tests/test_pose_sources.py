"""Pose sources: a verified source starts each object from its last verification, and only
from one made from the same camera."""

from dataclasses import replace

import numpy as np
import pytest

from grasp_demo.episodes.pose_sources import PoseSource
from perception.segmentation.mask_source import oracle_masks
from scenes import build_scene

pytestmark = pytest.mark.slow


def test_a_verified_source_keeps_the_last_frames_verifications_from_the_same_camera():
    with build_scene("ycb_table", seed=3, n_objects=3) as scene:
        frame = scene.render()
        masks = oracle_masks(frame)
        source = PoseSource("icp+verify", scene)
        first = source.estimate(frame, masks)
        assert first.verification and not any(v.from_prior for v in first.verification.values())
        again = source.estimate(frame, masks)
        kept = {n for n, v in again.verification.items() if v.from_prior}
        # every confident pose comes back from the last frame, at the same place
        assert kept == {n for n, c in first.confident.items() if c} and kept
        for n in kept:
            assert np.allclose(again.poses[n][:3, 3], first.poses[n][:3, 3], atol=0.002)
        shifted = frame.camera_to_world.copy()
        shifted[0, 3] += 0.01  # another camera pose: nothing carried over
        moved = replace(frame, camera_to_world=shifted)
        assert not any(v.from_prior for v in source.estimate(moved, masks).verification.values())
        fresh = PoseSource("icp+verify", scene, frame_priors=False)
        fresh.estimate(frame, masks)
        assert not any(v.from_prior for v in fresh.estimate(frame, masks).verification.values())
