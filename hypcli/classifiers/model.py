"""The classifier networks: k independent CNNs evaluated in one batched pass.

`EnsembleCNN` holds M separate networks (members). Every parameter is stored member-major,
`(M, ...)`, and the forward pass runs all members at once:

- the first convolution of every member sees the same frame, so it is one convolution with
  M x 32 output channels (member m owns channels [32m, 32m+32));
- each later convolution is one grouped convolution with `groups=M`;
- the fully connected layers are batched matrix products over the member axis.

An `Arch` may add, per convolution, batch normalisation and a max-pool (per channel, so they
batch over members as they are), dropout after the first hidden layer, more hidden layers, and
a "max" head that takes each channel's maximum over all positions instead of flattening the
feature map, so the layers above see a feature wherever in the frame it is.

No parameter is shared between members, so the ensemble computes exactly what M separate
`nn.Sequential` networks compute (`member_module` builds one, and a test checks the outputs
agree). Frames stay uint8 until `forward`, which divides by 255.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from hypcli.classifiers.archs import ARCHS, HEADS, Arch

NUM_CLASSES = 2


def conv_output_side(side: int, arch: Arch) -> int:
    side -= 2 * arch.crop
    for i, (_, kernel, stride) in enumerate(arch.convs):
        side = (side - kernel) // stride + 1
        pool_kernel, pool_stride = arch.pool(i)
        if pool_kernel:
            side = (side - pool_kernel) // pool_stride + 1
    return side


def member_seed(seed: int, subgoal: str, index: int) -> int:
    """The initialisation seed of member `index` of `subgoal`'s ensemble in a run seeded `seed`.

    It depends on the subgoal's name, not its position, so a member starts the same whether
    one subgoal or all of them are trained.
    """
    state = np.random.SeedSequence([int(seed), zlib.crc32(subgoal.encode()), int(index)])
    return int(state.generate_state(1, dtype=np.uint64)[0] & 0x7FFF_FFFF_FFFF_FFFF)


@dataclass
class PatchBatch:
    """One batch in patch terms: how often each patch occurs, the distinct pool windows it
    holds (rows of patch ids) and, for every pooled position (N, H2, W2), its window's row; the
    same for the second convolution's windows where the index has them."""

    counts: torch.Tensor
    windows: torch.Tensor
    where: torch.Tensor
    shape: tuple[int, int, int]
    conv_counts: torch.Tensor | None = None
    """How often each of the batch's distinct second-convolution windows occurs in it."""
    conv_windows: torch.Tensor | None = None
    """Those windows as rows of indices into `windows` (the batch's own pool windows)."""
    conv_where: torch.Tensor | None = None
    conv_shape: tuple[int, int, int] | None = None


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
        if self.arch.head not in HEADS:
            raise ValueError(f"unknown head '{self.arch.head}' (known: {', '.join(HEADS)})")
        m = self.members
        self.conv_weights = nn.ParameterList()
        self.conv_biases = nn.ParameterList()
        in_ch = c
        for out_ch, kernel, _ in self.arch.convs:
            self.conv_weights.append(nn.Parameter(torch.empty(m, out_ch, in_ch, kernel, kernel)))
            self.conv_biases.append(nn.Parameter(torch.empty(m, out_ch)))
            in_ch = out_ch
        if self.arch.batchnorm:  # per member and channel: scale 1, shift 0, running statistics
            self.bn_weights = nn.ParameterList(nn.Parameter(torch.ones(m, ch))
                                               for ch, _, _ in self.arch.convs)
            self.bn_biases = nn.ParameterList(nn.Parameter(torch.zeros(m, ch))
                                              for ch, _, _ in self.arch.convs)
            for i, (ch, _, _) in enumerate(self.arch.convs):
                self.register_buffer(f"bn_mean_{i}", torch.zeros(m, ch))
                self.register_buffer(f"bn_var_{i}", torch.ones(m, ch))
        self.flat = in_ch if self.arch.head == "max" else in_ch * side_h * side_w
        widths = [self.arch.hidden, *self.arch.more_hidden]
        self.fc1_weight = nn.Parameter(torch.empty(m, self.flat, self.arch.hidden))
        self.fc1_bias = nn.Parameter(torch.empty(m, 1, self.arch.hidden))
        self.fc2_weight = nn.Parameter(torch.empty(m, widths[-1], NUM_CLASSES))
        self.fc2_bias = nn.Parameter(torch.empty(m, 1, NUM_CLASSES))
        self.mid_weights = nn.ParameterList(nn.Parameter(torch.empty(m, a, b))
                                            for a, b in zip(widths, widths[1:]))
        self.mid_biases = nn.ParameterList(nn.Parameter(torch.empty(m, 1, b)) for b in widths[1:])
        self.dropout_generator: torch.Generator | None = None
        """Draws the dropout masks in training when set (the trainer seeds one per epoch)."""
        self.reset_parameters(seeds if seeds is not None else range(m))

    # -- initialisation -------------------------------------------------------------------

    def _fan_ins(self) -> list[int]:
        fans = [w.shape[2] * w.shape[3] * w.shape[4] for w in self.conv_weights]
        return fans + [self.flat, *(w.shape[1] for w in self.mid_weights), self.fc2_weight.shape[1]]

    def _layers(self) -> list[tuple[nn.Parameter, nn.Parameter]]:
        return [*zip(self.conv_weights, self.conv_biases), (self.fc1_weight, self.fc1_bias),
                *zip(self.mid_weights, self.mid_biases), (self.fc2_weight, self.fc2_bias)]

    def _bn(self, i: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor, torch.Tensor]:
        return (self.bn_weights[i], self.bn_biases[i], getattr(self, f"bn_mean_{i}"),
                getattr(self, f"bn_var_{i}"))

    def member_tensors(self) -> list[torch.Tensor]:
        """Every parameter and statistic, each of shape (M, ...), in a fixed order."""
        stats = [t for i in range(len(self.arch.convs)) for t in self._bn(i)[2:]] \
            if self.arch.batchnorm else []
        return [*self.parameters(), *stats]

    @torch.no_grad()
    def reset_parameters(self, seeds: Sequence[int]) -> None:
        """PyTorch's default init of Conv2d/Linear (U(+-1/sqrt(fan_in)) for weights and biases),
        drawn for each member from its own generator; BatchNorm starts at scale 1, shift 0."""
        seeds = list(seeds)
        if len(seeds) != self.members:
            raise ValueError(f"{len(seeds)} seeds for {self.members} members")
        for m, seed in enumerate(seeds):
            gen = torch.Generator().manual_seed(int(seed))
            for (weight, bias), fan_in in zip(self._layers(), self._fan_ins()):
                bound = 1.0 / float(np.sqrt(fan_in))
                weight[m].uniform_(-bound, bound, generator=gen)
                bias[m].uniform_(-bound, bound, generator=gen)
        if self.arch.batchnorm:
            for i in range(len(self.arch.convs)):
                scale, shift, mean, var = self._bn(i)
                scale.fill_(1.0), shift.zero_(), mean.zero_(), var.fill_(1.0)

    # -- forward --------------------------------------------------------------------------

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """uint8 frames (N, C, H, W) -> logits (N, M, 2); every member sees every frame."""
        return self.forward_float(obs.float().div_(255.0))

    def forward_float(self, x: torch.Tensor) -> torch.Tensor:
        """Frames in [0, 1]: (N, C, H, W) shared by all members, or (N, M, C, H, W), one copy
        per member (saliency uses that to get each member's own input gradient)."""
        m, arch = self.members, self.arch
        per_member = x.ndim == 5
        n = x.shape[0]
        if per_member:
            x = x.reshape(n, m * x.shape[2], x.shape[3], x.shape[4])
        if arch.crop:
            x = x[..., arch.crop:x.shape[-2] - arch.crop, arch.crop:x.shape[-1] - arch.crop]
        # oneDNN's CPU convolutions, grouped ones above all, run faster on NHWC tensors
        x = x.contiguous(memory_format=torch.channels_last)
        return self._layers_from(0, x, shared_input=not per_member)

    def forward_patches(self, patches: torch.Tensor, batch: PatchBatch) -> torch.Tensor:
        """Logits (N, M, 2) of a batch given in patch terms (`hypcli.classifiers.patches`):
        `patches` (U, C * k * k) in [0, 1], and the batch's patch counts and windows. The
        first stage (and the second, where the batch has its windows) runs on distinct
        patches and windows; the layers after them as in `forward`, whose function this is,
        up to float rounding."""
        m = self.members
        weight, bias = self.conv_weights[0], self.conv_biases[0]
        z = torch.addmm(bias.reshape(-1), patches, weight.reshape(m * weight.shape[1], -1).t())
        y = self._norm_relu_pool(0, z, batch.counts, lambda v: _max_of_rows(v, batch.windows))
        if batch.conv_windows is None or batch.conv_where is None or batch.conv_shape is None:
            n, h, w = batch.shape
            x = y[batch.where.view(-1)].view(n, h, w, -1).permute(0, 3, 1, 2)  # NHWC memory
            return self._layers_from(1, x, shared_input=False)
        # the second convolution on the batch's distinct windows over pooled positions
        weight, bias = self.conv_weights[1], self.conv_biases[1]
        rows, taps = batch.conv_windows.shape
        out_ch, in_ch = weight.shape[1], weight.shape[2]
        cols = y[batch.conv_windows].view(rows, taps, m, in_ch).permute(2, 0, 1, 3).reshape(m, rows, -1)
        kernels = weight.permute(0, 3, 4, 2, 1).reshape(m, taps * in_ch, out_ch)
        z = torch.baddbmm(bias.view(m, 1, out_ch), cols, kernels).transpose(0, 1).reshape(rows, -1)
        n = batch.conv_shape[0]
        pool_kernel, pool_stride = self.arch.pool(1)
        where = batch.conv_where
        if pool_kernel:  # each pooled position's window of rows, row by row
            where = where.unfold(1, pool_kernel, pool_stride).unfold(2, pool_kernel, pool_stride)
        h, w = where.shape[1:3]
        windows = where.reshape(n * h * w, -1)
        x = self._norm_relu_pool(1, z, batch.conv_counts,
                                 lambda v: _max_of_rows(v, windows).view(n, h, w, -1))
        x = x.permute(0, 3, 1, 2)
        return self._layers_from(2, x, shared_input=False)

    def _norm_relu_pool(self, i: int, z: torch.Tensor, counts: torch.Tensor,
                        pool: Callable[[torch.Tensor], torch.Tensor]) -> torch.Tensor:
        """Batch norm, ReLU and max-pool of convolution `i`, from its distinct outputs `z`
        (rows, channels) that occur `counts` times in the batch; `pool(v)` max-pools values
        given per row of `z` (channels last). Scale, shift and ReLU are monotone in their
        input, so they run after the pool: on x where the scale is positive, on -x where not."""
        if not self.arch.batchnorm:
            return F.relu(pool(z))
        scale, shift, running_mean, running_var = (t.reshape(-1) for t in self._bn(i))
        if self.training:
            weights = counts.to(z.dtype)
            total = weights.sum()
            mean = weights @ z / total
            var = weights @ (z - mean).square() / total
            with torch.no_grad():  # what F.batch_norm keeps: the unbiased variance
                running_mean.mul_(0.9).add_(mean.detach(), alpha=0.1)
                running_var.mul_(0.9).add_(var.detach() * (total / (total - 1)), alpha=0.1)
        else:
            mean, var = running_mean, running_var
        sign = torch.where(scale.detach() < 0, -1.0, 1.0)
        slope = scale * sign * torch.rsqrt(var + 1e-5)
        return F.relu(torch.addcmul(shift - mean * sign * slope, pool(z * sign), slope))

    def _layers_from(self, first: int, x: torch.Tensor, shared_input: bool) -> torch.Tensor:
        """The network from convolution `first` on (its input `x`) to the logits (N, M, 2);
        with `shared_input`, the first convolution's input is one frame for all members."""
        m, arch = self.members, self.arch
        n = x.shape[0]
        for i, ((_, _, stride), weight, bias) in enumerate(zip(arch.convs, self.conv_weights,
                                                               self.conv_biases)):
            if i < first:
                continue
            flat_w = weight.reshape(m * weight.shape[1], *weight.shape[2:])
            groups = 1 if (i == 0 and shared_input) else m
            x = F.conv2d(x, flat_w, bias.reshape(-1), stride=stride, groups=groups)
            if arch.batchnorm:  # channels are member-major, so one call normalises every member
                scale, shift, mean, var = self._bn(i)
                x = F.batch_norm(x, mean.view(-1), var.view(-1), scale.reshape(-1),
                                 shift.reshape(-1), training=self.training, momentum=0.1, eps=1e-5)
            x = F.relu(x, inplace=True)
            pool_kernel, pool_stride = arch.pool(i)
            if pool_kernel:
                x = F.max_pool2d(x, pool_kernel, pool_stride)
        if arch.head == "max":
            x = x.amax((2, 3)).reshape(n, m, self.flat).transpose(0, 1)   # (M, N, channels)
        else:
            x = x.contiguous().reshape(n, m, self.flat).transpose(0, 1)  # (M, N, flat), C-major
        x = F.relu(torch.baddbmm(self.fc1_bias, x, self.fc1_weight), inplace=True)
        if arch.dropout and self.training:
            keep = torch.empty_like(x).bernoulli_(1.0 - arch.dropout, generator=self.dropout_generator)
            x = x * keep / (1.0 - arch.dropout)
        for weight, bias in zip(self.mid_weights, self.mid_biases):
            x = F.relu(torch.baddbmm(bias, x, weight), inplace=True)
        x = torch.baddbmm(self.fc2_bias, x, self.fc2_weight)     # (M, N, 2)
        return x.transpose(0, 1)

    # -- members --------------------------------------------------------------------------

    def select(self, indices: Sequence[int]) -> EnsembleCNN:
        """A new ensemble holding copies of the given members, in that order."""
        idx = torch.as_tensor(list(indices), dtype=torch.long)
        sub = EnsembleCNN(self.arch, self.obs_shape, len(idx))
        sub.arch_name = self.arch_name
        with torch.no_grad():
            for dst, src in zip(sub.member_tensors(), self.member_tensors()):
                dst.copy_(src.index_select(0, idx))
        return sub.train(self.training)

    @torch.no_grad()
    def assign(self, indices: Sequence[int], other: EnsembleCNN) -> None:
        """Overwrite members `indices` with the members of `other` (same order)."""
        idx = torch.as_tensor(list(indices), dtype=torch.long)
        if len(idx) != other.members:
            raise ValueError(f"{len(idx)} slots for {other.members} members")
        for dst, src in zip(self.member_tensors(), other.member_tensors()):
            dst.index_copy_(0, idx, src.detach())

    def member_module(self, index: int) -> nn.Sequential:
        """Member `index` as a standalone torch network on [0, 1] frames (for checks and the
        loop-of-networks baseline of the benchmark). Its dropout draws from torch's global
        generator, so it matches the ensemble in eval mode, or in training without dropout."""
        arch = self.arch
        layers: list[nn.Module] = []
        if arch.crop:
            layers.append(_Crop(arch.crop))
        in_ch = self.obs_shape[0]
        for i, ((out_ch, kernel, stride), weight, bias) in enumerate(zip(
                arch.convs, self.conv_weights, self.conv_biases)):
            conv = nn.Conv2d(in_ch, out_ch, kernel, stride)
            with torch.no_grad():
                conv.weight.copy_(weight[index])
                conv.bias.copy_(bias[index])
            layers.append(conv)
            if arch.batchnorm:
                norm = nn.BatchNorm2d(out_ch, eps=1e-5, momentum=0.1)
                scale, shift, mean, var = self._bn(i)
                with torch.no_grad():
                    norm.weight.copy_(scale[index]), norm.bias.copy_(shift[index])
                    norm.running_mean.copy_(mean[index]), norm.running_var.copy_(var[index])
                layers.append(norm)
            layers.append(nn.ReLU())
            pool_kernel, pool_stride = arch.pool(i)
            if pool_kernel:
                layers.append(nn.MaxPool2d(pool_kernel, pool_stride))
            in_ch = out_ch
        layers += [nn.AdaptiveMaxPool2d(1), nn.Flatten()] if arch.head == "max" else [nn.Flatten()]
        fc1 = nn.Linear(self.flat, arch.hidden)
        with torch.no_grad():
            fc1.weight.copy_(self.fc1_weight[index].T)
            fc1.bias.copy_(self.fc1_bias[index, 0])
        layers += [fc1, nn.ReLU()]
        if arch.dropout:
            layers.append(nn.Dropout(arch.dropout))
        for weight, bias in [*zip(self.mid_weights, self.mid_biases), (self.fc2_weight, self.fc2_bias)]:
            linear = nn.Linear(weight.shape[1], weight.shape[2])
            with torch.no_grad():
                linear.weight.copy_(weight[index].T)
                linear.bias.copy_(bias[index, 0])
            layers += [linear, nn.ReLU()]
        layers.pop()  # no ReLU on the logits
        return nn.Sequential(*layers).train(self.training)

    def parameters_per_member(self) -> int:
        return sum(p[0].numel() for p in self.parameters())


def _max_of_rows(values: torch.Tensor, windows: torch.Tensor) -> torch.Tensor:
    """(rows, C) values, (P, taps) windows of row indices -> (P, C): each window's maximum
    per channel. The gradient goes to the window's first maximum, as max-pool's does; it is
    picked without autograd and gathered, so the backward pass scatters P x C values, not
    P x taps x C."""
    with torch.no_grad():  # max-pool's kernel (channels last) finds the firsts fastest
        taps = values[windows].unsqueeze(2).permute(0, 3, 1, 2)     # (P, C, taps, 1)
        first = F.max_pool2d(taps, (taps.shape[2], 1), return_indices=True)[1]
        rows = windows.gather(1, first.view(len(windows), -1))
    return values.gather(0, rows)


class _Crop(nn.Module):
    def __init__(self, pixels: int) -> None:
        super().__init__()
        self.pixels = pixels

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        p = self.pixels
        return x[..., p:x.shape[-2] - p, p:x.shape[-1] - p]
