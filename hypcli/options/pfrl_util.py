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


class RenderStates:
    """pfrl `batch_states` callable: a list of compact states -> a batch of frames.

    `as_float=False` keeps frames uint8 (the network scales them); `as_float=True` hands
    float32 pixels to observation normalizers, which need floating point input.
    """

    def __init__(self, renderer: LayoutRenderer, as_float: bool = False) -> None:
        self.renderer, self.as_float = renderer, as_float

    def __call__(self, states: Sequence[Any], device: torch.device,
                 phi: Callable[[Any], Any]) -> torch.Tensor:
        frames = torch.from_numpy(self.renderer.render(np.stack([phi(s) for s in states])))
        return (frames.float() if self.as_float else frames).to(device)
