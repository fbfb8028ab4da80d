"""Networks for options and controllers: a small CNN that reads a DoorMultiKey frame one grid
cell at a time, and a Nature-style Q-network for Montezuma's frame stacks.

DoorMultiKey frames are a grid of `cells` x `cells` tiles of `tile` px, centred with `pad` px
of border (8 x 10 px + 2 px = 84 px). The first convolution crops the border and uses a
tile-sized kernel and stride, so each position sees exactly one cell; a 3x3 convolution then
mixes neighbours. ~0.3M parameters and ~1.5M MACs a frame, a small fraction of the Nature
CNN's compute, which is what keeps the 15-option agent fast.

Because a DoorMultiKey frame is an exact function of its tile ids, that first convolution is a
lookup, and so is the 3x3 convolution after it (nine lookups a cell): `TileTorso` reads grids
of tile ids and computes the tables from the convolutions' weights and the renderer's tile
pixels at every forward pass, so it is the same function of the same parameters, with the
same gradients, without rendering a frame or running either convolution.
"""

from __future__ import annotations

import functools
import weakref

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

GRID_8X8 = (10, 2, 8)
"""(tile px, border px, cells per side) of the default 8x8 DoorMultiKey frame."""


def grid_of(renderer) -> tuple[int, int, int]:
    """The (tile, pad, cells) geometry of a `LayoutRenderer`'s frames."""
    return (renderer.tile_size, renderer.pad, renderer.layout.size)


class GridTorso(nn.Module):
    """Frames (N, C, H, W) -> features (N, hidden). `scale` maps inputs to ~[0, 1].

    The scale is folded into the first convolution's weights (conv(s*x) = conv_{s*w}(x)),
    which scales a few thousand weights instead of every pixel of every batch.
    """

    def __init__(self, in_channels: int = 3, hidden: int = 128, scale: float = 1 / 255,
                 grid: tuple[int, int, int] = GRID_8X8) -> None:
        super().__init__()
        self.scale, (self.tile, self.pad, cells) = scale, grid
        self.conv = nn.Conv2d(in_channels, 32, kernel_size=self.tile, stride=self.tile)
        self.net = nn.Sequential(
            nn.ReLU(), nn.Conv2d(32, 32, kernel_size=3, padding=1), nn.ReLU(),
            nn.Flatten(), nn.Linear(32 * cells * cells, hidden), nn.ReLU())
        self.span = (self.pad, self.pad + cells * self.tile)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        lo, hi = self.span
        h = F.conv2d(x[:, :, lo:hi, lo:hi].float(), self.conv.weight * self.scale, self.conv.bias,
                     stride=self.tile)
        return self.net(h)


class TileTorso(GridTorso):
    """Tile-id grids (N, cells, cells) -> features (N, hidden): `GridTorso` on the frames the
    ids render to, up to float rounding (the sums run in another order).

    conv1 at a cell is W1 . pixels(tile) * scale + b1, so it is a lookup into a table of every
    tile's embedding, one small matmul of W1 with the tiles' pixels. The 3x3 conv that follows
    sees relu(conv1) of nine neighbouring cells, each a function of one tile id: its output at
    a cell is b2 plus a sum of nine rows of the table W2[:, :, dy, dx] . relu(table), one per
    neighbour (cells off the grid add nothing, as the zero padding did), so it runs once per
    distinct neighbourhood of a batch, the neighbourhood's nine ids coded as one integer. Both tables are
    recomputed from the weights at every forward pass, so gradients reach W1 and W2 as they did
    through the convolutions, and the parameters and their names are `GridTorso`'s: state dicts
    load either way. `tiles` (T, C, tile, tile) uint8 is kept out of them.
    """

    def __init__(self, tiles: np.ndarray, in_channels: int = 3, hidden: int = 128, scale: float = 1 / 255,
                 grid: tuple[int, int, int] = GRID_8X8) -> None:
        super().__init__(in_channels, hidden, scale, grid)
        if tiles.shape[1:] != (in_channels, self.tile, self.tile):
            raise ValueError(f"tiles of shape {tiles.shape[1:]} do not fit a {self.tile}px conv over {in_channels} channels")
        if (len(tiles) + 1) ** 9 > torch.iinfo(torch.int64).max:
            raise ValueError(f"{len(tiles)} tiles are too many to code a 3x3 neighbourhood in 64 bits")
        self.register_buffer("patterns", torch.from_numpy(tiles.reshape(len(tiles), -1)).float(), persistent=False)
        self.n_tiles = len(tiles)

    def neighbours(self, ids: torch.Tensor) -> torch.Tensor:
        """(N, cells, cells) tile ids -> (N, cells^2, 9): the ids of each cell's 3x3
        neighbours, k = 3 dy + dx, and T for a neighbour off the grid."""
        n, cells, _ = ids.shape
        flat = torch.cat([ids.reshape(n, -1), ids.new_full((n, 1), self.n_tiles)], dim=1)
        return flat[:, neighbour_positions(cells)]

    def tables(self) -> torch.Tensor:
        """The 3x3 convolution's (9 (T + 1), out) table: row k (T + 1) + t is W2[:, :, dy, dx] .
        relu(conv1 of tile t), k = 3 dy + dx, and row k (T + 1) + T is zeros (off the grid)."""
        conv2 = self.net[1]
        embedding = F.relu(F.linear(self.patterns, self.conv.weight.flatten(1) * self.scale, self.conv.bias))
        table = torch.einsum("ti,oik->kto", embedding, conv2.weight.flatten(2))
        return torch.cat([table, table.new_zeros(9, 1, conv2.out_channels)], dim=1).flatten(0, 1)

    def tables_now(self) -> torch.Tensor:
        """`tables()`, remembered while no gradient is wanted of them and the weights they are
        built from hold the values they were built from: a target network's forward passes
        reuse one table until the next synchronisation, the greedy actions one until the next
        update, instead of rebuilding it at each call. The same computation on the same
        values, so the same floats. (Values, not versions, are compared: fused Adam steps the
        weights in place without bumping their versions.)"""
        weights = (self.conv.weight, self.conv.bias, self.net[1].weight)
        if torch.is_grad_enabled() and any(w.requires_grad for w in weights):
            return self.tables()
        found = _REMEMBERED_TABLES.get(self)
        if found is None or not all(torch.equal(a, b) for a, b in zip(found[0], weights)):
            found = _REMEMBERED_TABLES[self] = (tuple(w.detach().clone() for w in weights), self.tables())
        return found[1]

    def forward(self, ids: torch.Tensor) -> torch.Tensor:
        conv2, linear = self.net[1], self.net[4]
        base = self.n_tiles + 1
        powers, offsets = digit_weights(base)
        near = self.neighbours(ids)
        if len(ids) == 1:  # a greedy action: too few cells to gain from finding the distinct ones
            unique, inverse = near.view(-1, 9), None
        else:
            # the 3x3 convolution at a cell is a function of its nine neighbours' ids alone: run
            # it once per distinct neighbourhood in the batch (a few hundred of N x cells^2)
            codes, inverse = torch.unique((near * powers).sum(-1), return_inverse=True)
            unique = codes[:, None] // powers % base
        rows = (unique + offsets).flatten()
        # index_select, not indexing: a fifth of the time forward, half of it backward
        h = F.relu(conv2.bias + self.tables_now().index_select(0, rows).view(len(unique), 9, -1).sum(1))
        if inverse is not None:
            h = h.index_select(0, inverse.flatten())
        return F.relu(linear(h.view(len(ids), -1, h.shape[-1]).transpose(1, 2).flatten(1)))


def grid_torso(in_channels: int, hidden: int, grid: tuple[int, int, int],
               tiles: np.ndarray | None = None) -> GridTorso:
    """The frame torso, or with `tiles` (the renderer's tile pixels) the same on tile-id grids."""
    if tiles is None:
        return GridTorso(in_channels, hidden, grid=grid)
    return TileTorso(tiles, in_channels, hidden, grid=grid)


@functools.lru_cache
def digit_weights(base: int) -> tuple[torch.Tensor, torch.Tensor]:
    """What a neighbourhood's nine ids are coded and decoded with: the powers of `base` that make
    them one integer, and the offsets k * base of each neighbour's rows in the 3x3 table."""
    return base ** torch.arange(9), base * torch.arange(9)


@functools.lru_cache
def neighbour_positions(cells: int) -> torch.Tensor:
    """(cells^2, 9) positions of each cell's 3x3 neighbours in a flat grid of ids with one
    more position, cells^2, that stands for off the grid."""
    positions = np.pad(np.arange(cells * cells).reshape(cells, cells), 1, constant_values=cells * cells)
    near = np.stack([positions[dy:dy + cells, dx:dx + cells] for dy in range(3) for dx in range(3)], axis=-1)
    return torch.from_numpy(near.reshape(-1, 9))


_REMEMBERED_TABLES: weakref.WeakKeyDictionary[TileTorso, tuple[tuple[torch.Tensor, ...], torch.Tensor]] = \
    weakref.WeakKeyDictionary()
"""`TileTorso.tables_now`'s tables, outside the modules so that a pickled agent carries none."""


def q_network(n_actions: int, in_channels: int = 3, hidden: int = 128,
              grid: tuple[int, int, int] = GRID_8X8, tiles: np.ndarray | None = None) -> nn.Module:
    """A Q-function for pfrl's DQN: uint8 frames in, or with `tiles` (the renderer's tile pixels)
    tile-id grids through `TileTorso`; a DiscreteActionValue out."""
    from hypcli.options.pfrl_util import import_pfrl

    pfrl = import_pfrl()
    return nn.Sequential(grid_torso(in_channels, hidden, grid, tiles), nn.Linear(hidden, n_actions),
                         pfrl.q_functions.DiscreteActionValueHead())


def stack_q_network(n_actions: int, arch: str, hidden: int, stack: int = 4, side: int = 84) -> nn.Module:
    """A Q-function on uint8 (N, stack, side, side) frame stacks: the convolutions of the
    classifiers' `arch` (`hypcli.classifiers.model.ARCHS`), a `hidden`-unit layer, the actions."""
    from hypcli.classifiers.model import ARCHS
    from hypcli.options.pfrl_util import import_pfrl

    pfrl = import_pfrl()
    layers: list[nn.Module] = []
    channels = stack
    for out, kernel, stride in ARCHS[arch].convs:
        layers += [nn.Conv2d(channels, out, kernel, stride), nn.ReLU()]
        channels, side = out, (side - kernel) // stride + 1
    return nn.Sequential(PixelScale(), *layers, nn.Flatten(), nn.Linear(channels * side * side, hidden),
                         nn.ReLU(), nn.Linear(hidden, n_actions), pfrl.q_functions.DiscreteActionValueHead())


class PixelScale(nn.Module):
    """uint8 pixels -> floats in [0, 1]."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.float().div_(255.0)


class MaskedPolicyValue(nn.Module):
    """For pfrl's PPO: (frames, mask) -> (a categorical over the allowed choices, a value).

    Masked choices get a logit of -1e9, so their probability is exactly 0 and the entropy
    stays finite; a row with nothing allowed is treated as all allowed.
    """

    def __init__(self, n_choices: int, in_channels: int = 3, hidden: int = 128,
                 grid: tuple[int, int, int] = GRID_8X8) -> None:
        super().__init__()
        self.torso = GridTorso(in_channels, hidden, scale=1.0, grid=grid)
        self.policy, self.value = nn.Linear(hidden, n_choices), nn.Linear(hidden, 1)

    def forward(self, obs: tuple[torch.Tensor, torch.Tensor]):
        frames, mask = obs
        h = self.torso(frames)
        mask = mask | ~mask.any(dim=1, keepdim=True)
        logits = self.policy(h).masked_fill(~mask, -1e9)
        return torch.distributions.Categorical(logits=logits), self.value(h)
