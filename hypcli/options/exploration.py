"""Directed exploration for the options: where an epsilon-greedy option acts at random.

Uniform random actions explore DoorMultiKey badly. Holding the red key, a random walk drops it
about one step in seven and rarely gets from the key to the cell before the door
(docs/decisions.md).

`FrontierExplorer` replaces the random branch of epsilon-greedy by optimistic tabular
Q-learning over counted states (the agent's cell, direction, carried key and door: a
Go-Explore-style cell, see `COUNT_OVER`). An action never taken in a cell is worth 1; one
that was is worth gamma times the best value of the cell it led to, last time. Acting
greedily on these values walks to the nearest untried (cell, action) pair, so every action
is tried in every cell that can be reached, including "toggle" before the door with the
key in hand. The table is small (at most cells x actions entries) and a few sweeps of value
iteration over the learned transitions every `sweep_every` steps keep it current.

It uses no subgoal, no reward and no termination: the same explorer serves every method's
options, hypotheses or ground truth alike, and the flat DQN baseline.

An episode's end is where its untried actions never get tried: no step is ever taken from the
state an episode ends in. So with `seeks_goal` (the default, as every run so far) that state
keeps the value 1 of an unexplored one, and once the reachable pairs are all tried the explorer
walks to the goal by the shortest path it has seen. Alone, acting at every step with no learning,
it then solves the DoorMultiKey test tasks (spec doormultikey-planted, "explorer alone"), and an
option that stays at epsilon 1 (one whose termination never fires) inherits that planner.
Without `seeks_goal` a step that ends the episode is worth 0, as a state with no actions left
is, and the explorer stays an explorer.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

EXPLORATION = ("uniform", "frontier")
"""What the random branch of an exploring option's epsilon-greedy does."""

COUNT_OVER = {"frame": slice(None), "pose": slice(0, 5)}
"""What counts as one state for the count bonus and the explorer: the whole compact state (one
frame), or the agent's pose, carried key and door (the first five fields of `STATE_FIELDS`)."""


ENDED = -2
"""`FrontierExplorer.successor` of a pair whose step ended the episode (-1: never taken)."""


def count_key(state: np.ndarray, count_over: str) -> bytes:
    """The counted state of a compact state, as a dict key."""
    return np.asarray(state, dtype=np.int16)[COUNT_OVER[count_over]].tobytes()


class FrontierExplorer:
    """Optimistic tabular Q-values over (counted state, action); see the module docstring."""

    def __init__(self, n_actions: int, gamma: float = 0.9, sweeps: int = 20, sweep_every: int = 500,
                 seeks_goal: bool = True) -> None:
        self.n_actions, self.gamma, self.sweeps, self.sweep_every = n_actions, gamma, sweeps, sweep_every
        self.seeks_goal = seeks_goal
        self.index: dict[bytes, int] = {}
        self.values = np.ones((0, n_actions))
        self.successor = np.full((0, n_actions), -1, dtype=np.int64)  # -1: never taken
        self.steps = 0

    def _row(self, key: bytes) -> int:
        row = self.index.get(key)
        if row is None:
            row = self.index[key] = len(self.index)
            if row == len(self.values):
                grow = max(64, row)
                self.values = np.vstack([self.values, np.ones((grow, self.n_actions))])
                self.successor = np.vstack([self.successor, np.full((grow, self.n_actions), -1, dtype=np.int64)])
        return row

    def act(self, key: bytes) -> int:
        """The most promising action in `key`, ties broken at random by numpy's global generator."""
        row = self._row(key)  # first: it may grow the table
        values = self.values[row]
        best = np.flatnonzero(values >= values.max() - 1e-9)
        return int(best[np.random.randint(len(best))])

    def observe(self, key: bytes, action: int, next_key: bytes, ended: bool = False) -> None:
        """Learn that `action` in `key` led to `next_key` (whoever chose it); `ended`: the step
        ended the episode (worth 0 unless the explorer seeks the goal)."""
        row, nxt = self._row(key), self._row(next_key)
        if ended and not self.seeks_goal:
            self.successor[row, action], self.values[row, action] = ENDED, 0.0
        else:
            self.successor[row, action] = nxt
            self.values[row, action] = self.gamma * self.values[nxt].max()
        self.steps += 1
        if self.steps % self.sweep_every == 0:
            self.sweep()

    def sweep(self) -> None:
        """Value iteration over the transitions seen so far, untried pairs held at 1 and pairs that
        ended an episode (without `seeks_goal`) at 0."""
        n = len(self.index)
        values, successor = self.values[:n], self.successor[:n]
        tried, ended = successor >= 0, successor == ENDED
        for _ in range(self.sweeps):
            best = values.max(axis=1)
            values = np.where(ended, 0.0, np.where(tried, self.gamma * best[np.where(tried, successor, 0)], 1.0))
        self.values[:n] = values


class FrontierExploration:
    """A `FrontierExplorer` as the random branch of a learner's epsilon-greedy, over the counted
    states of the compact states the learner sees: the wiring the options and the flat DQN share."""

    def __init__(self, explorer: FrontierExplorer, count_over: str) -> None:
        self.explorer, self.count_over = explorer, count_over

    def random_action(self, state: np.ndarray) -> Callable[[], int]:
        """The random branch of a step from `state`: the explorer's most promising action there."""
        key = count_key(state, self.count_over)
        return lambda: self.explorer.act(key)

    def observe(self, state: np.ndarray, action: int, next_state: np.ndarray, ended: bool = False) -> None:
        """Teach the explorer one step, whoever chose its action; `ended`: it ended the episode."""
        self.explorer.observe(count_key(state, self.count_over), action, count_key(next_state, self.count_over),
                              ended)
