"""Weight initialisation for the point, pair and head layers (the CNN has batch norm of its own).

PyTorch's default init shrinks a signal about threefold per layer, so after a dozen
normalisation-free 1x1 layers every instance gives nearly the same global feature; through
LRBP's product of two such features, the difference across instances falls to a thousandth
of the mean, and the pose heads learn nothing for thousands of steps. He initialisation
keeps each layer's output at its input's scale.
"""

from __future__ import annotations

from collections.abc import Iterable

from torch import nn


def he_init_(module: nn.Module, skip: Iterable[nn.Module] = ()) -> None:
    """He-normal weights and zero biases for every Conv1d, Conv2d and Linear in `module`,
    except inside the modules in `skip` (the CNN, the output layers)."""
    skipped = {id(p) for m in skip for p in m.parameters()}
    for m in module.modules():
        if isinstance(m, nn.Conv1d | nn.Conv2d | nn.Linear) and id(m.weight) not in skipped:
            nn.init.kaiming_normal_(m.weight, nonlinearity="relu")
            if m.bias is not None:
                nn.init.zeros_(m.bias)
