"""The episode commands' shared options: the masks that fit the object set, and the second look
on wherever it can be taken, unless told otherwise."""

import argparse
from pathlib import Path

import pytest

from grasp_demo.episodes import options
from perception.segmentation.mask_choice import choose_masks


def test_the_masks_fit_the_object_set_unless_one_is_asked_for():
    assert choose_masks(None, None)[0] == "learned"  # the objects the network was trained on
    kind, why = choose_masks(None, Path("my_objects"))
    assert kind == "instances" and "my_objects" in why
    assert choose_masks("oracle", Path("my_objects")) == ("oracle", "as asked (--masks)")
    with pytest.raises(ValueError, match="choose one of learned, instances, oracle"):
        choose_masks("magic", None)


def _look(argv, sources=("wposenet+verify",)):
    p = argparse.ArgumentParser()
    options.add_second_look_arguments(p)
    a = p.parse_args(argv)
    return options.second_look(
        p, a.second_look, not a.no_hand_camera, a.look_margin, a.looks, sources
    )


def test_the_second_look_is_on_where_the_hand_camera_and_verification_are():
    assert _look([])
    assert not _look([], ("oracle",)) and not _look([], ("icp",))
    assert _look([], ("oracle", "icp+verify"))
    assert not _look(["--no-hand-camera"]) and not _look(["--no-second-look"])
    assert _look(["--second-look", "--looks", "1"])


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--second-look", "--no-hand-camera"], "looks with the hand camera"),
        (["--no-second-look", "--looks", "3"], "pass --second-look with them"),
        (["--look-margin", "-1"], "at least 0"),
        (["--looks", "0"], "at least 1"),
    ],
)
def test_contradictions_name_the_flags(argv, message, capsys):
    with pytest.raises(SystemExit):
        _look(argv)
    assert message in capsys.readouterr().err


def test_no_sleep_reaches_every_episode_and_its_scene():
    import mujoco

    from grasp_demo.episodes.episode import Episode, EpisodeConfig
    from grasp_demo.evaluation.grasp_success import EvaluationConfig

    p = argparse.ArgumentParser()
    options.add_sleep_argument(p)
    assert not p.parse_args([]).no_sleep and p.parse_args(["--no-sleep"]).no_sleep
    jobs = EvaluationConfig(episodes=2, sleep=False).episode_configs()
    assert [j.sleep for j in jobs] == [False, False] and jobs[0].plain()["sleep"] is False
    flag = int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    for sleep in (True, False):
        ep = Episode(EpisodeConfig(seed=2, n_objects=1, sleep=sleep))
        with ep.scene:
            assert bool(ep.scene.model.opt.enableflags & flag) == sleep
