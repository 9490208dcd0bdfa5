"""perception.distributed without torchrun: one process, no group (the two-process case is
tested through segmentation training in test_segmentation.py)."""

import torch

from perception.training import distributed


def test_without_torchrun_there_is_one_process(monkeypatch):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    monkeypatch.delenv("RANK", raising=False)
    device, rank, world = distributed.setup()
    assert (rank, world) == (0, 1)
    assert device.type == ("cuda" if torch.cuda.is_available() else "cpu")


def test_a_single_process_decides_alone():
    cpu = torch.device("cpu")
    assert distributed.any_rank(True, cpu) is True
    assert distributed.any_rank(False, cpu) is False
    distributed.teardown()  # nothing to tear down: no error
