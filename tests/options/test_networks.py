"""Option and controller networks: mode switches that do not walk the module tree."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from hypcli.options.networks import ModeFreeSequential, q_network


def test_mode_switch_flips_only_the_top_flag_and_keeps_outputs() -> None:
    torch.manual_seed(0)
    net = q_network(7)
    frames = torch.randint(0, 256, (4, 3, 84, 84), dtype=torch.uint8)
    before = net(frames).q_values
    net.eval()
    assert not net.training and all(m.training for m in net.modules() if m is not net)
    assert torch.equal(net(frames).q_values, before)
    net.train()
    assert net.training


def test_mode_dependent_layers_are_refused() -> None:
    with pytest.raises(ValueError, match="train/eval mode"):
        ModeFreeSequential(nn.Linear(2, 2), nn.Dropout(0.5))
    with pytest.raises(ValueError, match="train/eval mode"):
        ModeFreeSequential(nn.Sequential(nn.Conv2d(1, 1, 1), nn.BatchNorm2d(1)))
