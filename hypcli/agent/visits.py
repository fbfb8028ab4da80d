"""The states an agent run visited, and what every hypothesis said of them: `visited.npz`.

Scoring which member the controller should have chosen needs each member's answers on the
states of the run (ground truth is computed from the states when scoring, never shown to the
agent). The env counts every distinct state it steps into; at save time each termination
answers on each of them (classifier answers are memoised per state, so this re-reads them).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.layout import STATE_SIZE
from hypcli.atomic import atomic_path

VISITED = "visited.npz"
"""states (N, STATE_SIZE) int16, count (N,) visits, fires (N, options) bool."""


class VisitCountingEnv(DoorMultiKeyEnv):
    """DoorMultiKey that counts the distinct states its resets and steps lead to."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        self.visits: dict[bytes, int] = {}
        super().__init__(*args, **kwargs)

    def _count(self) -> None:
        key = self.get_state().tobytes()
        self.visits[key] = self.visits.get(key, 0) + 1

    def reset(self, *args: Any, **kwargs: Any):
        out = super().reset(*args, **kwargs)
        self._count()
        return out

    def step(self, action: int):
        out = super().step(action)
        self._count()
        return out


def visited_arrays(visits: dict[bytes, int], terminations: list[Any]) -> dict[str, np.ndarray]:
    """The visited states, their counts and every termination's answer on each."""
    states = np.frombuffer(b"".join(visits), dtype=np.int16).reshape(-1, STATE_SIZE)
    fires = np.zeros((len(states), len(terminations)), dtype=bool)
    for j, term in enumerate(terminations):
        if hasattr(term, "holds_many"):
            fires[:, j] = term.holds_many(states) if len(states) else False
        else:
            fires[:, j] = [term.holds(s) for s in states]
    return {"states": states, "count": np.fromiter(visits.values(), dtype=np.int64, count=len(visits)),
            "fires": fires}


def save_visited(folder: Path, visits: dict[bytes, int], terminations: list[Any]) -> None:
    """Write `visited.npz` atomically."""
    arrays = visited_arrays(visits, terminations)
    with atomic_path(Path(folder) / VISITED) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays)


def load_visited(folder: Path) -> dict[str, np.ndarray] | None:
    """`visited.npz` of a run, or None for runs recorded before it existed."""
    path = Path(folder) / VISITED
    if not path.is_file():
        return None
    with np.load(path) as npz:
        return {k: npz[k] for k in ("states", "count", "fires")}
