"""The classifier networks: k independent Nature-DQN-like CNNs evaluated in one batched pass.

`EnsembleCNN` holds M separate networks (members). Every parameter is stored member-major,
`(M, ...)`, and the forward pass runs all members at once:

- the first convolution of every member sees the same frame, so it is one convolution with
  M x 32 output channels (member m owns channels [32m, 32m+32));
- each later convolution is one grouped convolution with `groups=M`;
- the fully connected layers are batched matrix products over the member axis.

No parameter is shared between members, so the ensemble computes exactly what M separate
`nn.Sequential` networks compute (`member_module` builds one, and a test checks the outputs
agree). Frames stay uint8 until `forward`, which divides by 255.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

NUM_CLASSES = 2


@dataclass(frozen=True)
class Arch:
    """A CNN: convolutions (out_channels, kernel, stride), one hidden layer, two logits."""

    convs: tuple[tuple[int, int, int], ...]
    hidden: int


ARCHS: dict[str, Arch] = {
    # Mnih et al. 2015 (Nature DQN) torso and a 512-unit hidden layer: the paper's networks.
    "nature": Arch(convs=((32, 8, 4), (64, 4, 2), (64, 3, 1)), hidden=512),
    # Half the filters, one convolution fewer and a 128-unit layer: ~10x cheaper, for the demo
    # and the tests.
    "small": Arch(convs=((16, 8, 4), (32, 4, 2)), hidden=128),
}


def conv_output_side(side: int, arch: Arch) -> int:
    for _, kernel, stride in arch.convs:
        side = (side - kernel) // stride + 1
    return side


def member_seed(seed: int, subgoal: str, index: int) -> int:
    """The initialisation seed of member `index` of `subgoal`'s ensemble in a run seeded `seed`.

    It depends on the subgoal's name, not its position, so a member starts the same whether
    one subgoal or all of them are trained.
    """
    state = np.random.SeedSequence([int(seed), zlib.crc32(subgoal.encode()), int(index)])
    return int(state.generate_state(1, dtype=np.uint64)[0] & 0x7FFF_FFFF_FFFF_FFFF)


class EnsembleCNN(nn.Module):
    """M independent CNN classifiers over (C, H, W) frames, run in one batched forward pass."""

    def __init__(self, arch: str | Arch, obs_shape: Sequence[int], members: int,
                 seeds: Sequence[int] | None = None) -> None:
        super().__init__()
        self.arch_name = arch if isinstance(arch, str) else "custom"
        self.arch = ARCHS[arch] if isinstance(arch, str) else arch
        self.obs_shape = tuple(int(s) for s in obs_shape)
        self.members = int(members)
        if self.members < 1:
            raise ValueError("an ensemble needs at least one member")
        c, h, w = self.obs_shape
        side_h, side_w = conv_output_side(h, self.arch), conv_output_side(w, self.arch)
        if side_h < 1 or side_w < 1:
            raise ValueError(f"frames of {h}x{w} are too small for this architecture")
        m = self.members
        self.conv_weights = nn.ParameterList()
        self.conv_biases = nn.ParameterList()
        in_ch = c
        for out_ch, kernel, _ in self.arch.convs:
            self.conv_weights.append(nn.Parameter(torch.empty(m, out_ch, in_ch, kernel, kernel)))
            self.conv_biases.append(nn.Parameter(torch.empty(m, out_ch)))
            in_ch = out_ch
        self.flat = in_ch * side_h * side_w
        self.fc1_weight = nn.Parameter(torch.empty(m, self.flat, self.arch.hidden))
        self.fc1_bias = nn.Parameter(torch.empty(m, 1, self.arch.hidden))
        self.fc2_weight = nn.Parameter(torch.empty(m, self.arch.hidden, NUM_CLASSES))
        self.fc2_bias = nn.Parameter(torch.empty(m, 1, NUM_CLASSES))
        self.reset_parameters(seeds if seeds is not None else range(m))

    # -- initialisation -------------------------------------------------------------------

    def _fan_ins(self) -> list[int]:
        fans = [w.shape[2] * w.shape[3] * w.shape[4] for w in self.conv_weights]
        return fans + [self.flat, self.arch.hidden]

    def _layers(self) -> list[tuple[nn.Parameter, nn.Parameter]]:
        return [*zip(self.conv_weights, self.conv_biases), (self.fc1_weight, self.fc1_bias),
                (self.fc2_weight, self.fc2_bias)]

    @torch.no_grad()
    def reset_parameters(self, seeds: Sequence[int]) -> None:
        """PyTorch's default init of Conv2d/Linear (U(+-1/sqrt(fan_in)) for weights and biases),
        drawn for each member from its own generator."""
        seeds = list(seeds)
        if len(seeds) != self.members:
            raise ValueError(f"{len(seeds)} seeds for {self.members} members")
        for m, seed in enumerate(seeds):
            gen = torch.Generator().manual_seed(int(seed))
            for (weight, bias), fan_in in zip(self._layers(), self._fan_ins()):
                bound = 1.0 / float(np.sqrt(fan_in))
                weight[m].uniform_(-bound, bound, generator=gen)
                bias[m].uniform_(-bound, bound, generator=gen)

    # -- forward --------------------------------------------------------------------------

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """uint8 frames (N, C, H, W) -> logits (N, M, 2); every member sees every frame."""
        return self.forward_float(obs.float().div_(255.0))

    def forward_float(self, x: torch.Tensor) -> torch.Tensor:
        """Frames in [0, 1]: (N, C, H, W) shared by all members, or (N, M, C, H, W), one copy
        per member (saliency uses that to get each member's own input gradient)."""
        m = self.members
        per_member = x.ndim == 5
        n = x.shape[0]
        if per_member:
            x = x.reshape(n, m * x.shape[2], x.shape[3], x.shape[4])
        # oneDNN's CPU convolutions, grouped ones above all, run faster on NHWC tensors
        x = x.contiguous(memory_format=torch.channels_last)
        for i, ((_, _, stride), weight, bias) in enumerate(zip(self.arch.convs, self.conv_weights,
                                                               self.conv_biases)):
            flat_w = weight.reshape(m * weight.shape[1], *weight.shape[2:])
            groups = 1 if (i == 0 and not per_member) else m
            x = F.relu(F.conv2d(x, flat_w, bias.reshape(-1), stride=stride, groups=groups), inplace=True)
        x = x.contiguous().reshape(n, m, self.flat).transpose(0, 1)  # (M, N, flat), C-major
        x = F.relu(torch.baddbmm(self.fc1_bias, x, self.fc1_weight), inplace=True)
        x = torch.baddbmm(self.fc2_bias, x, self.fc2_weight)     # (M, N, 2)
        return x.transpose(0, 1)

    # -- members --------------------------------------------------------------------------

    def select(self, indices: Sequence[int]) -> EnsembleCNN:
        """A new ensemble holding copies of the given members, in that order."""
        idx = torch.as_tensor(list(indices), dtype=torch.long)
        sub = EnsembleCNN(self.arch, self.obs_shape, len(idx))
        sub.arch_name = self.arch_name
        with torch.no_grad():
            for dst, src in zip(sub.parameters(), self.parameters()):
                dst.copy_(src.index_select(0, idx))
        return sub

    @torch.no_grad()
    def assign(self, indices: Sequence[int], other: EnsembleCNN) -> None:
        """Overwrite members `indices` with the members of `other` (same order)."""
        idx = torch.as_tensor(list(indices), dtype=torch.long)
        if len(idx) != other.members:
            raise ValueError(f"{len(idx)} slots for {other.members} members")
        for dst, src in zip(self.parameters(), other.parameters()):
            dst.index_copy_(0, idx, src.detach())

    def member_module(self, index: int) -> nn.Sequential:
        """Member `index` as a standalone torch network on [0, 1] frames (for checks and the
        loop-of-networks baseline of the benchmark)."""
        layers: list[nn.Module] = []
        in_ch = self.obs_shape[0]
        for (out_ch, kernel, stride), weight, bias in zip(self.arch.convs, self.conv_weights,
                                                          self.conv_biases):
            conv = nn.Conv2d(in_ch, out_ch, kernel, stride)
            with torch.no_grad():
                conv.weight.copy_(weight[index])
                conv.bias.copy_(bias[index])
            layers += [conv, nn.ReLU()]
            in_ch = out_ch
        fc1, fc2 = nn.Linear(self.flat, self.arch.hidden), nn.Linear(self.arch.hidden, NUM_CLASSES)
        with torch.no_grad():
            fc1.weight.copy_(self.fc1_weight[index].T)
            fc1.bias.copy_(self.fc1_bias[index, 0])
            fc2.weight.copy_(self.fc2_weight[index].T)
            fc2.bias.copy_(self.fc2_bias[index, 0])
        layers += [nn.Flatten(), fc1, nn.ReLU(), fc2]
        return nn.Sequential(*layers)

    def parameters_per_member(self) -> int:
        return sum(p[0].numel() for p in self.parameters())
