"""The evaluation's pieces that need no rendered data: its colour-input diagnostic."""

import numpy as np
import pytest
import torch

from perception.data.images import IMAGENET_MEAN, IMAGENET_STD
from perception.errors import PerceptionError
from perception.evaluation.pose_evaluation import colour_input


def _normalised(rgb01: np.ndarray) -> torch.Tensor:
    x = (rgb01 - IMAGENET_MEAN) / IMAGENET_STD
    return torch.from_numpy(x.transpose(0, 3, 1, 2).astype(np.float32))


def test_grey_keeps_the_luminance_in_every_channel_and_none_keeps_nothing():
    rgb = np.random.default_rng(0).random((2, 8, 8, 3)).astype(np.float32)
    x = _normalised(rgb)
    assert torch.equal(colour_input(x, "as-is"), x)
    grey = colour_input(x, "grey").numpy().transpose(0, 2, 3, 1) * IMAGENET_STD + IMAGENET_MEAN
    luma = rgb @ np.array([0.299, 0.587, 0.114], np.float32)
    for c in range(3):
        np.testing.assert_allclose(grey[..., c], luma, atol=1e-5)
    assert torch.count_nonzero(colour_input(x, "none")) == 0
    with pytest.raises(PerceptionError, match="as-is, grey, none"):
        colour_input(x, "sepia")
