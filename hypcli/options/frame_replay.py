"""A memory-lean replay for frame-stack observations (4x84x84 uint8) on pfrl's DQN.

pfrl stores whatever the agent observes, so a stack-valued observation costs a full 28 KB
stack per transition (and its next state another, where the env hands out fresh arrays).
Here every 84x84 frame is stored once, in a ring (`FrameStore`), and the agent observes a
*handle*: the int id of the newest frame of its stack. The stack of handle h is frames
h-3..h, which holds because an episode pushes its whole first stack and then one frame per
step (`start`/`advance`). pfrl's DQN, `PrioritizedReplayBuffer` and explorers are used
unchanged: the handles go through them like any observation, and DQN's `batch_states` hook
(`FrameReplayBuffer.batch_states`) turns a list of handles into a (N, 4, 84, 84) batch.

The ring is bounded in frames: when a frame is overwritten, the (oldest, since pfrl evicts
first-in first-out) transitions that still point at it are dropped from the replay before the
next append or sample, so a sampled batch never reads a recycled frame.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch

from hypcli.options.pfrl_util import import_pfrl
from hypcli.options.priority_tree import fast_memory

FrameShape = tuple[int, int]


class FrameStore:
    """A ring of `capacity` uint8 frames addressed by ever-increasing ids.

    Id i lives in slot i % capacity and is readable while i >= `oldest`. A stack handle h
    names the `stack` consecutive ids h-stack+1..h.
    """

    def __init__(self, capacity: int, frame_shape: FrameShape = (84, 84), stack: int = 4) -> None:
        if capacity < stack:
            raise ValueError(f"a frame store of {capacity} frames cannot hold a {stack}-frame stack")
        self.capacity, self.stack, self.frame_shape = int(capacity), int(stack), tuple(frame_shape)
        self.frames = np.empty((self.capacity, *self.frame_shape), dtype=np.uint8)
        self.next_id = 0
        self._offsets = np.arange(1 - self.stack, 1, dtype=np.int64)

    @property
    def oldest(self) -> int:
        """The oldest id still stored."""
        return max(0, self.next_id - self.capacity)

    def push(self, frame: np.ndarray) -> int:
        """Store one frame; returns its id."""
        fid = self.next_id
        self.frames[fid % self.capacity] = frame
        self.next_id += 1
        return fid

    def start(self, stack: np.ndarray) -> int:
        """Store a whole (stack, H, W) observation (an episode's first); returns its handle."""
        if stack.shape != (self.stack, *self.frame_shape):
            raise ValueError(f"expected a {(self.stack, *self.frame_shape)} stack, got {stack.shape}")
        for frame in stack:
            handle = self.push(frame)
        return handle

    def advance(self, stack: np.ndarray) -> int:
        """Store the newest frame of the next observation of the same episode; its handle."""
        return self.push(stack[-1])

    def live(self, handle: int) -> bool:
        """Whether every frame of the handle's stack is still stored."""
        return handle - self.stack + 1 >= self.oldest and handle < self.next_id

    def stacks(self, handles: Sequence[int]) -> np.ndarray:
        """The (N, stack, H, W) uint8 observations that the handles stand for."""
        ids = np.asarray(handles, dtype=np.int64)
        if ids.size and (ids.min() - self.stack + 1 < self.oldest or ids.max() >= self.next_id):
            raise IndexError(f"stack handles {int(ids.min())}..{int(ids.max())} outside the "
                             f"stored frames {self.oldest}..{self.next_id - 1}")
        return self.frames[(ids[:, None] + self._offsets) % self.capacity]

    @property
    def nbytes(self) -> int:
        return int(self.frames.nbytes)


_pfrl = import_pfrl()


class FrameReplayBuffer(_pfrl.replay_buffers.PrioritizedReplayBuffer):
    """pfrl's `PrioritizedReplayBuffer` over stack handles, with the frames in a `FrameStore`
    (and hypcli's `PriorityBuffer`, which samples as pfrl's does, as its memory).

    Turn env observations into handles with `frames.start` / `frames.advance` and pass
    `batch_states` to the DQN. `store` shares a store the env already pushes frames into
    (`hypcli.options.frames.StackFrames`). Prioritized kwargs (alpha, beta0, betasteps, ...) pass through;
    transitions are one-step only. `frame_capacity` defaults to 1.25 x `capacity` + one
    stack, which holds `capacity` transitions when episodes last 16 steps or more (an episode
    of L steps uses L + 4 frames); shorter episodes leave fewer transitions in the replay.
    """

    def __init__(self, capacity: int, frame_capacity: int | None = None, stack: int = 4,
                 frame_shape: FrameShape = (84, 84), store: FrameStore | None = None,
                 **prioritized: Any) -> None:
        if prioritized.get("num_steps", 1) != 1:
            raise ValueError("the frame replay stores one-step transitions only")
        super().__init__(capacity=capacity, **prioritized)
        fast_memory(self)
        frames = frame_capacity if frame_capacity is not None else capacity + capacity // 4 + stack
        self.frames = store if store is not None else FrameStore(frames, frame_shape, stack)

    def _prune(self) -> None:
        """Drop the oldest transitions whose state frames were overwritten."""
        data, oldest = self.memory.data, self.frames.oldest + self.frames.stack - 1
        while data and data[0][0]["state"] < oldest:
            self.memory.popleft()

    def append(self, state: int, action: Any, reward: float, next_state: int | None = None,
               next_action: Any = None, is_state_terminal: bool = False, env_id: int = 0,
               **kwargs: Any) -> None:
        self._prune()
        super().append(int(state), action, reward, None if next_state is None else int(next_state),
                       next_action, is_state_terminal, env_id, **kwargs)

    def sample(self, n: int) -> list:
        self._prune()
        return super().sample(n)

    def batch_states(self, states: Sequence[int], device: torch.device,
                     phi: Callable[[Any], Any]) -> torch.Tensor:
        """pfrl `batch_states`: handles -> a (N, stack, H, W) uint8 tensor. `phi` is not
        applied (handles are not observations; the network scales the pixels)."""
        return torch.from_numpy(self.frames.stacks(states)).to(device)
