"""The classifier networks by name: `Arch` describes one, `ARCHS` names them. Apart from the
torch modules (`hypcli.classifiers.model`) so that a config checks its `arch` without torch."""

from __future__ import annotations

from dataclasses import dataclass

HEADS = ("flatten", "max")


@dataclass(frozen=True)
class Arch:
    """A CNN: convolutions (out_channels, kernel, stride), hidden layers, two logits.

    `hidden` is the width of the first hidden layer and `more_hidden` the widths of any after
    it (ReLU after each). `batchnorm` puts BatchNorm2d after each convolution (before its
    ReLU); `pools` gives a max-pool (kernel, stride) after each convolution's ReLU, (0, 0) for
    none; `dropout` is the drop probability after the first hidden layer. `crop` pixels are cut
    from every side of the frame first (DoorMultiKey frames carry 2 px of padding, so a crop
    of 2 aligns convolutions with the grid's 10 px tiles). `head` is "flatten" (every position
    has its own weights) or "max" (each channel's maximum over all positions).
    """

    convs: tuple[tuple[int, int, int], ...]
    hidden: int
    more_hidden: tuple[int, ...] = ()
    batchnorm: bool = False
    pools: tuple[tuple[int, int], ...] = ()
    dropout: float = 0.0
    crop: int = 0
    head: str = "flatten"

    def pool(self, i: int) -> tuple[int, int]:
        return self.pools[i] if i < len(self.pools) else (0, 0)


ARCHS: dict[str, Arch] = {
    # Mnih et al. 2015 (Nature DQN) torso and a 512-unit hidden layer: the paper's networks.
    "nature": Arch(convs=((32, 8, 4), (64, 4, 2), (64, 3, 1)), hidden=512),
    # Half the filters, one convolution fewer and a 128-unit layer: ~10x cheaper, for the demo
    # and the tests.
    "small": Arch(convs=((16, 8, 4), (32, 4, 2)), hidden=128),
    # The authors' MiniGrid classifier (portable_options, `MinigridCNN`): Conv(32, k5, s2) + BN
    # + ReLU + MaxPool(3, 2), Conv(64, k3, s2) + BN + ReLU + MaxPool(4, 2), Linear 750 + ReLU,
    # Dropout 0.1, Linear 100 + ReLU, Linear 2. (Their convolutions have no bias; ours keep one,
    # which BatchNorm's mean subtraction cancels, so the functions are the same.)
    "minigrid": Arch(convs=((32, 5, 2), (64, 3, 2)), hidden=750, more_hidden=(100,),
                     batchnorm=True, pools=((3, 2), (4, 2)), dropout=0.1),
    # The same torso and layers, but the head takes each channel's maximum over positions.
    "minigrid-max": Arch(convs=((32, 5, 2), (64, 3, 2)), hidden=750, more_hidden=(100,),
                         batchnorm=True, pools=((3, 2), (4, 2)), dropout=0.1, head="max"),
    # One position per grid cell: the 2 px padding cropped, a 10x10 stride-10 convolution
    # (one output per 10 px tile), a 1x1 convolution mixing channels within the cell, then the
    # maximum over cells. Cheap (~0.4M multiply-adds a frame) and blind to where things are.
    "cells-max": Arch(convs=((32, 10, 10), (64, 1, 1)), hidden=128, crop=2, head="max"),
}
