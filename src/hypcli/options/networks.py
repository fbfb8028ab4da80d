"""Networks for options and controllers: a small CNN aligned with the grid's tiles.

The first convolution has a 12 px kernel and a 10 px stride, so on the 84 px frame (an 80 px
grid of 10 px tiles with 2 px of padding) each window holds exactly one whole tile: the net
reads one cell per position, then mixes neighbours. This is ~0.3M parameters and ~2M MACs a
frame, about a tenth of the Nature CNN's compute, which is what keeps the 15-option agent fast.
"""

from __future__ import annotations

import torch
from torch import nn


class GridTorso(nn.Module):
    """Frames (N, C, 84, 84) -> features (N, hidden). `scale` maps inputs to ~[0, 1]."""

    def __init__(self, in_channels: int = 3, hidden: int = 128, scale: float = 1 / 255) -> None:
        super().__init__()
        self.scale = scale
        self.net = nn.Sequential(
            nn.Conv2d(in_channels, 32, kernel_size=12, stride=10), nn.ReLU(),
            nn.Conv2d(32, 32, kernel_size=3, padding=1), nn.ReLU(),
            nn.Flatten(), nn.Linear(32 * 8 * 8, hidden), nn.ReLU())

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.net(x.float() * self.scale)


def q_network(n_actions: int, in_channels: int = 3, hidden: int = 128) -> nn.Module:
    """A Q-function for pfrl's DQN: uint8 frames in, a DiscreteActionValue out."""
    from hypcli.options.pfrl_util import import_pfrl

    pfrl = import_pfrl()
    return nn.Sequential(GridTorso(in_channels, hidden), nn.Linear(hidden, n_actions),
                         pfrl.q_functions.DiscreteActionValueHead())


def policy_value_network(n_choices: int, in_channels: int = 3, hidden: int = 128) -> nn.Module:
    """A categorical policy and a value head on one torso, for pfrl's PPO (normalized inputs)."""
    from hypcli.options.pfrl_util import import_pfrl

    pfrl = import_pfrl()
    return nn.Sequential(
        GridTorso(in_channels, hidden, scale=1.0),
        pfrl.nn.Branched(nn.Sequential(nn.Linear(hidden, n_choices),
                                       pfrl.policies.SoftmaxCategoricalHead()),
                         nn.Linear(hidden, 1)))
