"""How a domain's states become the frames an option's networks read: one adapter per domain.

An option set never sees frames itself. Its env hands out compact states, the adapter builds
the Q-network and the replay for them, and turns a batch of states into frames inside pfrl's
`batch_states` hook, so a replay holds states, not frames:

- `GridFrames` (DoorMultiKey): a state is the env's 22-byte vector; frames are rendered from it.
- `StackFrames` (Montezuma): a state is a handle into a ring of 84x84 frames (`FrameStore`)
  that the env pushes each new frame into; a handle stands for the 4-frame stack ending there.

With torso "tiles", a DoorMultiKey network reads no frames (`TileTorso`):
`LayoutRenderer.tile_ids` gives the grid of tile ids that a state's frame is drawn from.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np
from torch import nn

from hypcli.envs.render import LayoutRenderer
from hypcli.errors import HypError
from hypcli.options.networks import grid_of, q_network, stack_q_network
from hypcli.options.pfrl_util import RenderStates
from hypcli.options.priority_tree import prioritized_replay


class Frames(Protocol):
    """What an option set needs to know of a domain's states."""

    states_repeat: bool
    """Whether a state can come back (then terminations memoise their answers by state)."""

    def render(self, states: np.ndarray) -> np.ndarray: ...

    def q_network(self, n_actions: int, hidden: int, torso: str = "frames") -> nn.Module: ...

    def replay(self, capacity: int) -> Any: ...

    def batch_states(self, replay: Any, torso: str = "frames") -> Any: ...


class GridFrames:
    """DoorMultiKey: compact states, rendered to 3x84x84 frames by the task's renderer."""

    states_repeat = True

    def __init__(self, renderer: LayoutRenderer) -> None:
        self.renderer = renderer

    def render(self, states: np.ndarray) -> np.ndarray:
        return self.renderer.render(states)

    def q_network(self, n_actions: int, hidden: int, torso: str = "frames") -> nn.Module:
        tiles = self.renderer.tiles if torso == "tiles" else None
        return q_network(n_actions, hidden=hidden, grid=grid_of(self.renderer), tiles=tiles)

    def replay(self, capacity: int) -> Any:
        return prioritized_replay(capacity)

    def batch_states(self, replay: Any, torso: str = "frames") -> RenderStates:
        return RenderStates(self.renderer, tile_ids=torso == "tiles")


class StackFrames:
    """Montezuma: frame-store handles for 4x84x84 stacks, on the `arch` Nature-style torso.

    The store holds 1.25 x `capacity` frames and one stack: `capacity` transitions of episodes
    of 16 steps or more (see `FrameReplayBuffer`). One store serves the env and the replay.
    """

    states_repeat = False

    def __init__(self, capacity: int, arch: str) -> None:
        from hypcli.options.frame_replay import FrameStore

        self.capacity, self.arch = capacity, arch
        self.store = FrameStore(capacity + capacity // 4 + 4)

    def render(self, states: np.ndarray) -> np.ndarray:
        return self.store.stacks(states)

    def q_network(self, n_actions: int, hidden: int, torso: str = "frames") -> nn.Module:
        if torso != "frames":
            raise HypError(f"torso '{torso}' reads DoorMultiKey's tile ids; Montezuma's options read "
                           "frame stacks (torso 'frames')")
        return stack_q_network(n_actions, self.arch, hidden, self.store.stack)

    def replay(self, capacity: int) -> Any:
        from hypcli.options.frame_replay import FrameReplayBuffer

        return FrameReplayBuffer(capacity=capacity, store=self.store)

    def batch_states(self, replay: Any, torso: str = "frames") -> Any:
        return replay.batch_states
