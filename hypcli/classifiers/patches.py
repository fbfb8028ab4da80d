"""The first convolution of a classifier as a lookup of the distinct patches in its data.

A DoorMultiKey frame is an exact function of its tile ids, so the 5x5 pixel patches the first
convolution sees recur across positions and frames: 3,000 frames of 1,600 positions each hold
about 1,100 distinct patches, and the max-pool windows over those positions about 3,600
distinct combinations. `PatchIndex` finds them once for the training data (exactly: a hash
sorts them and every position is then compared with its patch), and `EnsembleCNN.forward_patches`
computes the first stage (convolution, batch norm, ReLU, max-pool) on the distinct patches of a
batch instead of on every position of every frame:

- the convolution is one matrix product of the distinct patches with the weights;
- batch norm's statistics are sums over the batch's positions, so each patch's output is
  weighted by how often it occurs in the batch;
- a batch-norm scale and shift followed by ReLU is nondecreasing in its input where the scale
  is positive (and nonincreasing where it is negative), so the max-pool of their output is
  their output at the max-pool (min-pool) of the convolution's: the pool runs first, over the
  distinct windows, and the rest on the pooled values only.

The second convolution, where there is one, sees windows of pooled positions, which recur too
(~700 distinct in a batch's 2,592): it runs as one batched matrix product over the batch's
distinct windows, its batch norm and max-pool as above.

This is the same function as the convolution path with the same gradients, computed in
another order, so results agree up to float rounding (a test checks outputs and gradients).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import torch

from hypcli.classifiers.model import Arch, PatchBatch

_HASH_SEED = 0x5EED

MAX_DISTINCT_SHARE = 0.25
"""The lookup is refused where more than this share of all positions hold distinct patches:
it would cost more than the convolution it replaces."""


def _window_hashes(frames: np.ndarray, kernel: int, stride: int, out: int,
                   multipliers: np.ndarray) -> np.ndarray:
    """(N, C, H, W) -> (N, out, out) uint64: a sum of each kernel x kernel window's values
    times `multipliers` (C, kernel, kernel), wrapping around 2**64."""
    n, c = frames.shape[:2]
    span = stride * (out - 1) + 1
    total = np.zeros((n, out, out), dtype=np.uint64)
    for ch in range(c):
        for dy in range(kernel):
            for dx in range(kernel):
                values = frames[:, ch, dy:dy + span:stride, dx:dx + span:stride].astype(np.uint64)
                total += values * multipliers[ch, dy, dx]
    return total


def _distinct(keys: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Sorted distinct keys' first positions, and each key's index among them."""
    _, first, inverse = np.unique(keys.reshape(-1), return_index=True, return_inverse=True)
    return first, inverse.reshape(keys.shape)


def _distinct_windows(id_maps: list[np.ndarray], kernel: int, stride: int,
                      rng: np.random.Generator) -> tuple[np.ndarray, list[np.ndarray]]:
    """The distinct kernel x kernel windows (at `stride`) of id maps (N_i, S, S), as rows of
    ids (row by row), and which one sits at every window position of each map."""
    side = id_maps[0].shape[-1]
    out = (side - kernel) // stride + 1
    span = stride * (out - 1) + 1
    offsets = [(dy, dx) for dy in range(kernel) for dx in range(kernel)]
    rows = np.concatenate([np.stack([ids[:, dy:dy + span:stride, dx:dx + span:stride]
                                     for dy, dx in offsets], axis=-1).reshape(-1, len(offsets))
                           for ids in id_maps]).astype(np.int64)
    multipliers = rng.integers(1, 2**63, size=len(offsets), dtype=np.uint64) * 2 + 1
    first, inverse = _distinct(rows.astype(np.uint64) @ multipliers)
    windows = rows[first]
    if not np.array_equal(windows[inverse], rows):
        raise ValueError("two distinct windows share a hash")
    sizes = np.cumsum([0, *(len(ids) * out * out for ids in id_maps)])
    return windows, [inverse[lo:hi].reshape(len(ids), out, out).astype(np.int64)
                     for ids, lo, hi in zip(id_maps, sizes, sizes[1:])]


@dataclass
class PatchIndex:
    """The distinct first-layer patches and pool windows of some frames, and where they are.

    `patches` (U, C * k * k) holds each distinct patch in the weights' (channel, row, column)
    order; `patch_ids[i]` (N_i, H1, W1) names the patch at every position of the first
    convolution's output for frame array i; `windows` (Q, pk * pk) names the patches in each
    distinct max-pool window, row by row; `window_ids[i]` (N_i, H2, W2) names the window at
    every pooled position. Where there is a second convolution, `conv_windows` (R, k2 * k2)
    and `conv_ids[i]` (N_i, H3, W3) do the same for its windows over the pooled positions.
    """

    patches: torch.Tensor
    patch_ids: list[torch.Tensor]
    windows: torch.Tensor
    window_ids: list[torch.Tensor]
    conv_windows: torch.Tensor | None = None
    conv_ids: list[torch.Tensor] | None = None

    @classmethod
    def build(cls, arrays: Sequence[np.ndarray], arch: Arch) -> PatchIndex:
        """Index uint8 frame arrays (N_i, C, H, W) of one shape for `arch`'s first stage."""
        _, kernel, stride = arch.convs[0]
        pool_kernel, pool_stride = arch.pool(0)
        pool_kernel, pool_stride = (pool_kernel, pool_stride) if pool_kernel else (1, 1)
        crop = arch.crop
        frames = [a[..., crop:a.shape[-2] - crop, crop:a.shape[-1] - crop] if crop else a
                  for a in arrays]
        c, h, w = frames[0].shape[1:]
        if h != w:
            raise ValueError("the patch lookup needs square frames")
        side = (h - kernel) // stride + 1
        rng = np.random.default_rng(_HASH_SEED)
        multipliers = rng.integers(1, 2**63, size=(c, kernel, kernel), dtype=np.uint64) * 2 + 1
        hashes = np.concatenate([_window_hashes(f, kernel, stride, side, multipliers).reshape(-1)
                                 for f in frames])
        first, inverse = _distinct(hashes)
        if len(first) > MAX_DISTINCT_SHARE * len(hashes):
            raise ValueError(f"the frames repeat too little for it: {len(first):,} distinct "
                             f"patches in {len(hashes):,} positions")
        # the distinct patches, cut from the frames at their first positions
        sizes = [len(f) * side * side for f in frames]
        starts = np.cumsum([0, *sizes])
        patches = np.empty((len(first), c, kernel, kernel), dtype=np.uint8)
        for f, lo, hi in zip(frames, starts, starts[1:]):
            take = (first >= lo) & (first < hi)
            frame, rest = np.divmod(first[take] - lo, side * side)
            y, x = np.divmod(rest, side)
            for dy in range(kernel):
                for dx in range(kernel):
                    patches[take, :, dy, dx] = f[frame, :, y * stride + dy, x * stride + dx]
        span = stride * (side - 1) + 1
        patch_ids = []
        for f, lo, hi in zip(frames, starts, starts[1:]):
            ids = inverse[lo:hi].reshape(len(f), side, side)
            for dy in range(kernel):  # every position holds its patch, not just its hash
                for dx in range(kernel):
                    if not np.array_equal(f[:, :, dy:dy + span:stride, dx:dx + span:stride],
                                          patches[ids, :, dy, dx].transpose(0, 3, 1, 2)):
                        raise ValueError("two distinct patches share a hash")
            patch_ids.append(ids)
        pool_windows, window_ids = _distinct_windows(patch_ids, pool_kernel, pool_stride, rng)
        conv_windows, conv_ids = None, None
        if len(arch.convs) > 1:
            _, kernel2, stride2 = arch.convs[1]
            conv_windows, conv_ids = _distinct_windows(window_ids, kernel2, stride2, rng)
        return cls(torch.from_numpy(patches.reshape(len(patches), -1)),
                   [torch.from_numpy(i.astype(np.int64)) for i in patch_ids],
                   torch.from_numpy(pool_windows),
                   [torch.from_numpy(i) for i in window_ids],
                   None if conv_windows is None else torch.from_numpy(conv_windows),
                   None if conv_ids is None else [torch.from_numpy(i) for i in conv_ids])

    def batch(self, picks: Sequence[torch.Tensor | None]) -> PatchBatch:
        """The batch of frames `picks[i]` of array i (None: none), concatenated in that order."""
        def gather(ids: list[torch.Tensor]) -> torch.Tensor:
            return torch.cat([i[p] for i, p in zip(ids, picks) if p is not None])

        patch_ids, window_ids = gather(self.patch_ids), gather(self.window_ids)
        counts = torch.bincount(patch_ids.view(-1), minlength=len(self.patches))
        used, local = _used(window_ids, len(self.windows))
        batch = PatchBatch(counts, self.windows[used], local[window_ids], tuple(window_ids.shape))
        if self.conv_windows is not None and self.conv_ids is not None:
            conv_ids = gather(self.conv_ids)
            used2, local2 = _used(conv_ids, len(self.conv_windows))
            where2 = local2[conv_ids]
            batch.conv_counts = torch.bincount(where2.view(-1), minlength=len(used2))
            batch.conv_windows = local[self.conv_windows[used2]]
            batch.conv_where, batch.conv_shape = where2, tuple(conv_ids.shape)
        return batch

    def float_patches(self) -> torch.Tensor:
        """The patches as floats in [0, 1], as the convolution path scales frames."""
        return self.patches.float().div_(255.0)


def _used(ids: torch.Tensor, size: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The distinct values of `ids` (in [0, size)), ascending, and every value's position
    among them (-1 for values absent): torch.unique's answer without its sort."""
    present = torch.zeros(size, dtype=torch.bool)
    present[ids.view(-1)] = True
    used = present.nonzero().view(-1)
    local = torch.full((size,), -1, dtype=torch.long)
    local[used] = torch.arange(len(used))
    return used, local


