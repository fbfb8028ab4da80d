"""Quiet pfrl import, and batch builders that render compact states only when a model needs them.

Agents are given the env's compact int16 state (22 bytes) as their observation, so pfrl's
replay buffers hold those vectors instead of 3x84x84 frames; frames are rendered in batches
inside pfrl's `batch_states` hook, on the way into the network.
"""

from __future__ import annotations

import contextlib
import io
from collections.abc import Callable, Sequence
from types import ModuleType
from typing import Any

import numpy as np
import torch

from hypcli.envs.render import LayoutRenderer


def import_pfrl() -> ModuleType:
    """`import pfrl` without the notice about the old gym package that it prints to stderr."""
    with contextlib.redirect_stderr(io.StringIO()):
        import pfrl
    return pfrl


def identity(x: Any) -> Any:
    """The observation as it is: pfrl's `phi` for agents that observe compact states."""
    return x


class RenderStates:
    """pfrl `batch_states` callable: a list of compact states -> a batch of frames, or with
    `tile_ids` the grids of tile ids they are drawn from (what `TileTorso` reads).

    `as_float=False` keeps frames uint8 (the network scales them); `as_float=True` hands
    float32 pixels to observation normalizers, which need floating point input.
    """

    def __init__(self, renderer: LayoutRenderer, as_float: bool = False, tile_ids: bool = False) -> None:
        self.renderer, self.as_float, self.tile_ids = renderer, as_float, tile_ids

    def __call__(self, states: Sequence[Any], device: torch.device,
                 phi: Callable[[Any], Any]) -> torch.Tensor:
        stacked = np.stack([phi(s) for s in states])
        if self.tile_ids:
            return torch.from_numpy(self.renderer.tile_ids(stacked)).to(device)
        frames = torch.from_numpy(self.renderer.render(stacked))
        return (frames.float() if self.as_float else frames).to(device)


class RenderMaskedStates:
    """pfrl `batch_states` callable for a masked controller: (state, mask) pairs -> (float
    frames, bool masks)."""

    def __init__(self, renderer: LayoutRenderer) -> None:
        self.render = RenderStates(renderer, as_float=True)

    def __call__(self, obs: Sequence[Any], device: torch.device,
                 phi: Callable[[Any], Any]) -> tuple[torch.Tensor, torch.Tensor]:
        frames = self.render([o[0] for o in obs], device, phi)
        masks = torch.from_numpy(np.stack([o[1] for o in obs])).to(device)
        return frames, masks


class FrameNormalizer(torch.nn.Module):
    """pfrl's EmpiricalNormalization applied to the frames of (frames, mask) observations."""

    def __init__(self, shape: tuple[int, ...], clip_threshold: float) -> None:
        super().__init__()
        pfrl = import_pfrl()
        self.norm = pfrl.nn.EmpiricalNormalization(shape, clip_threshold=clip_threshold)

    def experience(self, obs: tuple[torch.Tensor, torch.Tensor]) -> None:
        self.norm.experience(obs[0])

    def forward(self, obs: tuple[torch.Tensor, torch.Tensor], update: bool = True):
        return self.norm(obs[0], update=update), obs[1]
