"""DoorMultiKey: MiniGrid DoorKey with red, green and blue keys, where only red opens the door.

A task is a layout seed. The seed fixes the wall column, the door height, the agent's start
and the keys' positions, and every reset of the task returns that layout.

The whole state of a task fits in a small int16 vector (see `STATE_FIELDS`), which is what
datasets store per sample and what `LayoutRenderer` turns back into the exact frame.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Door, Goal, Key
from minigrid.minigrid_env import MiniGridEnv

KEY_COLORS = ("red", "green", "blue")
"""Key colour order; `carrying` in a state is an index into it, -1 for nothing."""

DOOR_OPEN, DOOR_CLOSED, DOOR_LOCKED = 0, 1, 2
"""Door states, as minigrid encodes them."""

STATE_FIELDS = ("agent_x", "agent_y", "agent_dir", "carrying", "door",
                "red_x", "red_y", "green_x", "green_y", "blue_x", "blue_y")
"""Columns of a compact state vector; a carried key's position is (-1, -1)."""

STATE_SIZE = len(STATE_FIELDS)
MISSION = "pick up the red key, open the door and get to the goal"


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


def _solvable(agent: tuple[int, int], keys: list[tuple[int, int]], left: list[tuple[int, int]],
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
        if _solvable(agent, keys, left, door_front):
            return Layout(task_seed=task_seed, size=size, wall_x=wall_x, door_y=door_y,
                          agent_start=(agent[0], agent[1], int(rng.integers(4))),
                          key_starts=tuple(keys))


class DoorMultiKeyEnv(MiniGridEnv):
    """The DoorMultiKey task, observed as the full top-down RGB view, 3x84x84 uint8.

    `task_seed` fixes the layout. Without it, `reset(seed=s)` selects layout `s` and later
    resets without a seed keep it, so one seed is one task either way.

    `random_start=True` gives the paper authors' reset distribution for agent runs: the wall,
    door, goal and the agent's start stay the layout's, but every reset moves the three keys to
    random distinct cells of the left room (redrawn until every key and the door can be
    reached), and each key starts carried with probability `carried_probability`. Only one
    object can be carried, so when several keys draw "carried" one of them is picked at random.
    """

    def __init__(self, task_seed: int | None = None, size: int = 8, max_steps: int | None = None,
                 tile_size: int = 10, obs_size: int = 84, render_mode: str | None = None,
                 random_start: bool = False, carried_probability: float = 0.1,
                 **kwargs: Any) -> None:
        from hypcli.envs.render import LayoutRenderer

        super().__init__(mission_space=MissionSpace(mission_func=lambda: MISSION), grid_size=size,
                         max_steps=max_steps or 10 * size * size, see_through_walls=True,
                         render_mode=render_mode, tile_size=tile_size, **kwargs)
        self._fixed_seed = task_seed
        self.random_start, self.carried_probability = random_start, carried_probability
        self._start_carried: Key | None = None
        self.layout = make_layout(task_seed if task_seed is not None else 0, size)
        self._renderer_cls = LayoutRenderer
        self.renderer = LayoutRenderer(self.layout, tile_size=tile_size, obs_size=obs_size)
        self.observation_space = gym.spaces.Box(0, 255, (3, obs_size, obs_size), np.uint8)
        self.keys = [Key(color) for color in KEY_COLORS]
        self.door = Door("red", is_locked=True)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None and self._fixed_seed is None and seed != self.layout.task_seed:
            self.layout = make_layout(seed, self.width)
            self.renderer = self._renderer_cls(self.layout, tile_size=self.renderer.tile_size,
                                               obs_size=self.renderer.obs_size)
        obs, info = super().reset(seed=seed, options=options)
        if self._start_carried is not None:  # minigrid's reset empties the hands after _gen_grid
            self.carrying = self._start_carried
            obs = self.gen_obs()
        return obs, info

    def _gen_grid(self, width: int, height: int) -> None:
        layout = self.layout
        self.grid = Grid(width, height)
        self.grid.wall_rect(0, 0, width, height)
        self.grid.vert_wall(layout.wall_x, 0)
        self.door = Door("red", is_locked=True)
        self.grid.set(*layout.door, self.door)
        self.put_obj(Goal(), *layout.goal)
        self.keys = [Key(color) for color in KEY_COLORS]
        ax, ay, adir = layout.agent_start
        starts, carried = (self._random_keys() if self.random_start else (layout.key_starts, -1))
        self._start_carried = None
        for i, (key, pos) in enumerate(zip(self.keys, starts)):
            if i == carried:
                self._start_carried, key.cur_pos = key, np.array([-1, -1])
            else:
                self.put_obj(key, *pos)
        self.agent_pos, self.agent_dir = (ax, ay), adir
        self.mission = MISSION

    def _random_keys(self) -> tuple[list[tuple[int, int]], int]:
        """Random distinct left-room cells for the keys, and the index of a carried key (-1: none)."""
        layout, rng = self.layout, self.np_random
        agent = layout.agent_start[:2]
        cells = [c for c in layout.left_cells() if c != agent]
        door_front = (layout.wall_x - 1, layout.door_y)
        while True:
            keys = [cells[i] for i in rng.choice(len(cells), size=len(KEY_COLORS), replace=False)]
            if _solvable(agent, keys, layout.left_cells(), door_front):
                break
        drawn = np.flatnonzero(rng.random(len(KEY_COLORS)) < self.carried_probability)
        return keys, int(rng.choice(drawn)) if len(drawn) else -1

    def gen_obs(self) -> np.ndarray:
        """The full-grid frame; skips minigrid's partial-view encoding, which we never use."""
        return self.renderer.render(self.get_state()[None])[0]

    def get_state(self) -> np.ndarray:
        """The current state as a compact int16 vector (see `STATE_FIELDS`)."""
        carrying = -1
        if self.carrying is not None:
            carrying = KEY_COLORS.index(self.carrying.color)
        door = DOOR_OPEN if self.door.is_open else (DOOR_LOCKED if self.door.is_locked else DOOR_CLOSED)
        keys: list[int] = []
        for i, key in enumerate(self.keys):
            pos = (-1, -1) if i == carrying or key.cur_pos is None else tuple(key.cur_pos)
            keys.extend(int(v) for v in pos)
        ax, ay = self.agent_pos
        return np.array([ax, ay, self.agent_dir, carrying, door, *keys], dtype=np.int16)

    def set_state(self, state: np.ndarray) -> None:
        """Put the task into `state`, which must be a state of this layout."""
        ax, ay, adir, carrying, door = (int(v) for v in state[:5])
        for key in self.keys:
            if key.cur_pos is not None and tuple(key.cur_pos) != (-1, -1):
                if self.grid.get(*key.cur_pos) is key:
                    self.grid.set(*key.cur_pos, None)
        self.carrying = None
        for i, key in enumerate(self.keys):
            kx, ky = int(state[5 + 2 * i]), int(state[6 + 2 * i])
            if i == carrying:
                self.carrying = key
                key.cur_pos = np.array([-1, -1])
            else:
                self.grid.set(kx, ky, key)
                key.cur_pos = np.array([kx, ky])
        self.door.is_open = door == DOOR_OPEN
        self.door.is_locked = door == DOOR_LOCKED
        self.agent_pos, self.agent_dir = (ax, ay), adir
