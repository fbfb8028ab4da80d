"""The layout of a DoorMultiKey task, and the compact state vector that describes it.

A task is a layout seed. The seed fixes the wall column, the door height, the agent's start
and the keys' positions. The whole state of a task fits in a small int16 vector (see
`STATE_FIELDS`): what datasets store per sample, what the env reports and what
`LayoutRenderer` turns back into the exact frame.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

KEY_COLORS = ("red", "green", "blue")
"""Key colour order; `carrying` in a state is an index into it, -1 for nothing."""

DOOR_OPEN, DOOR_CLOSED, DOOR_LOCKED = 0, 1, 2
"""Door states, as minigrid encodes them."""

STATE_FIELDS = ("agent_x", "agent_y", "agent_dir", "carrying", "door",
                "red_x", "red_y", "green_x", "green_y", "blue_x", "blue_y")
"""Columns of a compact state vector; a carried key's position is (-1, -1)."""

STATE_SIZE = len(STATE_FIELDS)


@dataclass(frozen=True)
class Layout:
    """The fixed parts of one task: what its seed decides."""

    task_seed: int
    size: int
    wall_x: int
    door_y: int
    agent_start: tuple[int, int, int]
    key_starts: tuple[tuple[int, int], ...]

    @property
    def goal(self) -> tuple[int, int]:
        return (self.size - 2, self.size - 2)

    @property
    def door(self) -> tuple[int, int]:
        return (self.wall_x, self.door_y)

    def left_cells(self) -> list[tuple[int, int]]:
        return [(x, y) for y in range(1, self.size - 1) for x in range(1, self.wall_x)]

    def right_cells(self) -> list[tuple[int, int]]:
        return [(x, y) for y in range(1, self.size - 1) for x in range(self.wall_x + 1, self.size - 1)]

    def start_state(self) -> np.ndarray:
        """The state every episode of this task begins in."""
        ax, ay, adir = self.agent_start
        keys = [c for pos in self.key_starts for c in pos]
        return np.array([ax, ay, adir, -1, DOOR_LOCKED, *keys], dtype=np.int16)


def _reachable(start: tuple[int, int], free: set[tuple[int, int]]) -> set[tuple[int, int]]:
    seen, todo = {start}, deque([start])
    while todo:
        x, y = todo.popleft()
        for nxt in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)):
            if nxt in free and nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


def solvable(agent: tuple[int, int], keys: list[tuple[int, int]], left: list[tuple[int, int]],
              door_front: tuple[int, int]) -> bool:
    """Every key can be reached (stood next to) and, holding red, the door can be reached."""
    free = set(left) - set(keys)
    reach = _reachable(agent, free)
    def adjacent(cell: tuple[int, int]) -> bool:
        x, y = cell
        return any(n in reach for n in ((x + 1, y), (x - 1, y), (x, y + 1), (x, y - 1)))
    if not all(adjacent(k) for k in keys):
        return False
    reach_with_red = _reachable(agent, free | {keys[0]})
    return door_front in reach_with_red


def make_layout(task_seed: int, size: int = 8) -> Layout:
    """The layout of task `task_seed`, drawn from its own generator so it depends on nothing else.

    The wall column is drawn from [3, size-3] (DoorKey draws from [2, size-3]): a left room one
    cell wide lets the three keys wall the agent in. Layouts where a key or the door cannot be
    reached are redrawn.
    """
    if size < 6:
        raise ValueError("DoorMultiKey needs a grid of at least 6x6")
    rng = np.random.default_rng(task_seed)
    while True:
        wall_x = int(rng.integers(3, size - 2))
        door_y = int(rng.integers(1, size - 1))
        left = [(x, y) for y in range(1, size - 1) for x in range(1, wall_x)]
        door_front = (wall_x - 1, door_y)
        spots = [c for c in left if c != door_front]
        picks = rng.choice(len(spots), size=3, replace=False)
        keys = [spots[i] for i in picks]
        agent_cells = [c for c in left if c not in keys]
        agent = agent_cells[int(rng.integers(len(agent_cells)))]
        if solvable(agent, keys, left, door_front):
            return Layout(task_seed=task_seed, size=size, wall_x=wall_x, door_y=door_y,
                          agent_start=(agent[0], agent[1], int(rng.integers(4))),
                          key_starts=tuple(keys))
