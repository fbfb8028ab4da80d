"""Ground truth for the subgoals: the single source of the "perfect termination" oracle.

Predicates are computed on compact states, so they apply alike to datasets, to replay and
to a live env (`env_predicates`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from hypcli.envs.layout import DOOR_OPEN, KEY_COLORS, Layout

if TYPE_CHECKING:
    from hypcli.envs.doormultikey import DoorMultiKeyEnv

MINIGRID_SUBGOALS = ("CollectBlueKey", "CollectGreenKey", "CollectRedKey", "OpenRedDoor", "GoToGoal")


def predicate_table(states: np.ndarray, layout: Layout) -> dict[str, np.ndarray]:
    """For (N, STATE_SIZE) states, a boolean (N,) array per subgoal."""
    states = np.atleast_2d(states)
    carrying = states[:, 3]
    gx, gy = layout.goal
    return {
        "CollectBlueKey": carrying == KEY_COLORS.index("blue"),
        "CollectGreenKey": carrying == KEY_COLORS.index("green"),
        "CollectRedKey": carrying == KEY_COLORS.index("red"),
        "OpenRedDoor": states[:, 4] == DOOR_OPEN,
        "GoToGoal": (states[:, 0] == gx) & (states[:, 1] == gy),
    }


def env_predicates(env: DoorMultiKeyEnv) -> dict[str, bool]:
    """Which subgoals hold in the env's current state (evaluate before a reset)."""
    table = predicate_table(env.get_state()[None], env.layout)
    return {name: bool(value[0]) for name, value in table.items()}


def subgoal_holds(env: DoorMultiKeyEnv, subgoal: str) -> bool:
    """Whether one subgoal holds in the env's current state."""
    return env_predicates(env)[subgoal]
