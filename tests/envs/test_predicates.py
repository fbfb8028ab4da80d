"""The ground-truth subgoal predicates."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from minigrid.core.actions import Actions

from hypcli.envs import DOORMULTIKEY_ID
from hypcli.envs.layout import DOOR_CLOSED, DOOR_OPEN, KEY_COLORS
from hypcli.envs.predicates import MINIGRID_SUBGOALS, env_predicates, predicate_table, subgoal_holds


def test_start_state_satisfies_nothing() -> None:
    env = gym.make(DOORMULTIKEY_ID, task_seed=1).unwrapped
    env.reset()
    assert env_predicates(env) == {name: False for name in MINIGRID_SUBGOALS}


def test_picking_up_red_key() -> None:
    env = gym.make(DOORMULTIKEY_ID, task_seed=1).unwrapped
    env.reset()
    layout = env.layout
    kx, ky = layout.key_starts[0]
    state = layout.start_state()
    # stand next to the red key, facing it, on any free side
    for (dx, dy), direction in (((-1, 0), 0), ((1, 0), 2), ((0, -1), 1), ((0, 1), 3)):
        cell = (kx + dx, ky + dy)
        if cell in layout.left_cells() and cell not in layout.key_starts:
            state[:3] = (*cell, direction)
            break
    env.set_state(state)
    env.step(Actions.pickup)
    holds = env_predicates(env)
    assert holds["CollectRedKey"] and not holds["CollectGreenKey"] and not holds["CollectBlueKey"]


def test_door_can_close_again() -> None:
    env = gym.make(DOORMULTIKEY_ID, task_seed=0).unwrapped
    env.reset()
    layout = env.layout
    state = layout.start_state()
    state[:5] = (layout.wall_x - 1, layout.door_y, 0, 0, DOOR_OPEN)
    state[5:7] = -1
    env.set_state(state)
    assert subgoal_holds(env, "OpenRedDoor")
    env.step(Actions.toggle)
    assert env.get_state()[4] == DOOR_CLOSED
    assert not subgoal_holds(env, "OpenRedDoor")


def test_table_matches_state_fields() -> None:
    env = gym.make(DOORMULTIKEY_ID, task_seed=0).unwrapped
    layout = env.layout
    states = np.repeat(layout.start_state()[None], 3, axis=0)
    states[0, 3] = KEY_COLORS.index("blue")
    states[1, :2] = layout.goal
    states[1, 4] = DOOR_OPEN
    table = predicate_table(states, layout)
    assert table["CollectBlueKey"].tolist() == [True, False, False]
    assert table["GoToGoal"].tolist() == [False, True, False]
    assert table["OpenRedDoor"].tolist() == [False, True, False]
