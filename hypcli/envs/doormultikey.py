"""DoorMultiKey: MiniGrid DoorKey with red, green and blue keys, where only red opens the door.

A task is a layout seed (see `hypcli.envs.layout`), and every reset of the task returns that
layout. The env reports its state as the layout module's compact int16 vector and draws its
frames with `LayoutRenderer`.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from minigrid.core.grid import Grid
from minigrid.core.mission import MissionSpace
from minigrid.core.world_object import Door, Goal, Key
from minigrid.minigrid_env import MiniGridEnv

from hypcli.envs.layout import DOOR_CLOSED, DOOR_LOCKED, DOOR_OPEN, KEY_COLORS, make_layout, solvable
from hypcli.envs.render import LayoutRenderer

MISSION = "pick up the red key, open the door and get to the goal"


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
        super().__init__(mission_space=MissionSpace(mission_func=lambda: MISSION), grid_size=size,
                         max_steps=max_steps or 10 * size * size, see_through_walls=True,
                         render_mode=render_mode, tile_size=tile_size, **kwargs)
        self._fixed_seed = task_seed
        self.random_start, self.carried_probability = random_start, carried_probability
        self._start_carried: Key | None = None
        self.layout = make_layout(task_seed if task_seed is not None else 0, size)
        self.renderer = LayoutRenderer(self.layout, tile_size=tile_size, obs_size=obs_size)
        self.observation_space = gym.spaces.Box(0, 255, (3, obs_size, obs_size), np.uint8)
        self.keys = [Key(color) for color in KEY_COLORS]
        self.door = Door("red", is_locked=True)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if seed is not None and self._fixed_seed is None and seed != self.layout.task_seed:
            self.layout = make_layout(seed, self.width)
            self.renderer = LayoutRenderer(self.layout, tile_size=self.renderer.tile_size,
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
            if solvable(agent, keys, layout.left_cells(), door_front):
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
