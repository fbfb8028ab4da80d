"""Planted ensembles: K hypotheses per subgoal, exactly one of them the true predicate.

They test reward-guided disambiguation with members whose rightness we control. Each
decoy is a failure mode this project measured in learned members:

- `location`: fires where the subgoal was reached in seed 0, whatever the layout: the agent
  faces seed 0's cell of the key (CollectXKey) or of the door (OpenRedDoor). That is what a
  head that reads every cell at a fixed position learns. The goal is the same cell in every
  layout, so for GoToGoal this kind would be the truth; there it falls back to `shifted`.
- `other`: another subgoal's true predicate (CollectGreenKey in the place of CollectRedKey).
- `shifted`: the true predicate one cell off: the agent faces the cell next to the key or
  the door (in this layout), or stands next to the goal.
- `never`: never fires; its option always runs to the timeout.
- `always`: fires in every state. With choice masking (the default) a member that already
  holds is masked out, so the controller can never choose it; without masking its option
  ends after one step.

A kind with several variants (the four offsets of `shifted`, the other subgoals of `other`)
gives the j-th decoy of that kind in a subgoal its j-th variant, cycling when K - 1 exceeds
them; repeated decoys are still separate options with their own policies.

Where the true member sits among a subgoal's K is drawn from the run's seed; `placement`
says where, and which kind every member is, for run.json and for scoring.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from hypcli.envs.layout import KEY_COLORS, Layout, make_layout
from hypcli.envs.predicates import MINIGRID_SUBGOALS, predicate_table
from hypcli.errors import HypError

DECOY_KINDS = ("location", "other", "shifted", "never", "always")
"""The decoy kinds, in the order `mixed` deals them out."""

MIXED = "mixed"
"""All decoy kinds, dealt out in turn across the subgoals' decoys."""

OTHER_SUBGOALS = {
    "CollectBlueKey": ("CollectGreenKey", "CollectRedKey", "OpenRedDoor", "GoToGoal"),
    "CollectGreenKey": ("CollectBlueKey", "CollectRedKey", "OpenRedDoor", "GoToGoal"),
    "CollectRedKey": ("CollectGreenKey", "CollectBlueKey", "OpenRedDoor", "GoToGoal"),
    "OpenRedDoor": ("CollectRedKey", "GoToGoal", "CollectGreenKey", "CollectBlueKey"),
    "GoToGoal": ("OpenRedDoor", "CollectRedKey", "CollectGreenKey", "CollectBlueKey"),
}
"""For `other` decoys: the subgoals whose predicates stand in, nearest confusion first."""

OFFSETS = ((-1, 0), (0, -1), (1, 0), (0, 1))
"""For `shifted` decoys: one cell off, in this order (left and up of the goal are floor)."""

DIR_VEC = np.array([(1, 0), (0, 1), (-1, 0), (0, -1)], dtype=np.int16)
"""MiniGrid's agent directions 0-3 as (dx, dy)."""

SEED0 = make_layout(0)
"""The labeled data's layout: where `location` decoys look."""


def parse_decoys(decoys: str) -> tuple[str, ...]:
    """'mixed' or comma-separated decoy kinds -> the kinds; HypError naming an unknown one."""
    kinds = DECOY_KINDS if decoys.strip() == MIXED else tuple(k.strip() for k in decoys.split(","))
    unknown = [k for k in kinds if k not in DECOY_KINDS]
    if unknown or not kinds:
        raise HypError(f"unknown decoy kind '{unknown[0] if unknown else decoys}'; choose "
                       f"{MIXED} or a comma-separated list of {', '.join(DECOY_KINDS)}")
    return kinds


def _facing(states: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """(N,) whether the agent faces cell (x, y): one cell, or one per state as (N, 2)."""
    front = states[:, :2] + DIR_VEC[states[:, 2] % 4]
    return np.all(front == np.broadcast_to(cells, front.shape), axis=1)


def decoy_holds(kind: str, variant: int, subgoal: str, states: np.ndarray, layout: Layout) -> np.ndarray:
    """(N,) where decoy `kind` (its `variant`) of `subgoal` fires on (N, STATE_SIZE) states."""
    states = np.atleast_2d(np.asarray(states, dtype=np.int16))
    if kind == "never":
        return np.zeros(len(states), dtype=bool)
    if kind == "always":
        return np.ones(len(states), dtype=bool)
    if kind == "other":
        others = OTHER_SUBGOALS[subgoal]
        return predicate_table(states, layout)[others[variant % len(others)]]
    if kind == "location" and subgoal != "GoToGoal":
        if subgoal == "OpenRedDoor":
            return _facing(states, np.array(SEED0.door, dtype=np.int16))
        color = subgoal.removeprefix("Collect").removesuffix("Key").lower()
        return _facing(states, np.array(SEED0.key_starts[KEY_COLORS.index(color)], dtype=np.int16))
    if kind in ("shifted", "location"):
        off = np.array(OFFSETS[variant % len(OFFSETS)], dtype=np.int16)
        if subgoal == "GoToGoal":
            return np.all(states[:, :2] == np.array(layout.goal, dtype=np.int16) + off, axis=1)
        if subgoal == "OpenRedDoor":
            return _facing(states, np.array(layout.door, dtype=np.int16) + off)
        i = KEY_COLORS.index(subgoal.removeprefix("Collect").removesuffix("Key").lower())
        key = states[:, 5 + 2 * i:7 + 2 * i]
        return _facing(states, key + off) & (key[:, 0] >= 0)
    raise HypError(f"unknown decoy kind '{kind}'")


class PlantedTermination:
    """One member of a planted ensemble: the true predicate (`kind` 'true') or a decoy."""

    def __init__(self, subgoal: str, member: int, kind: str, variant: int, layout: Layout) -> None:
        self.subgoal, self.member, self.kind, self.variant, self.layout = subgoal, member, kind, variant, layout
        self.name = f"{subgoal}/m{member}"

    def holds_many(self, states: np.ndarray) -> np.ndarray:
        """(N,) whether the member fires on each of (N, STATE_SIZE) states."""
        if self.kind == "true":
            return predicate_table(states, self.layout)[self.subgoal]
        return decoy_holds(self.kind, self.variant, self.subgoal, states, self.layout)

    def holds(self, state: np.ndarray) -> bool:
        return bool(self.holds_many(np.asarray(state)[None])[0])


def placement(k: int, decoys: str, seed: int, subgoals: tuple[str, ...] = MINIGRID_SUBGOALS
              ) -> dict[str, dict[str, Any]]:
    """Per subgoal: the true member's index (drawn from `seed`) and every member's kind and
    variant. The decoys' kinds are dealt out in turn, continuing from subgoal to subgoal."""
    if k < 1:
        raise HypError(f"a planted ensemble needs at least 1 member per subgoal, not {k}")
    kinds = parse_decoys(decoys)
    rng = np.random.default_rng(seed)
    table, dealt = {}, 0
    for subgoal in subgoals:
        true = int(rng.integers(k))
        members, used = [], {kind: 0 for kind in kinds}
        for m in range(k):
            if m == true:
                members.append({"kind": "true", "variant": 0})
                continue
            kind = kinds[dealt % len(kinds)]
            dealt += 1
            members.append({"kind": kind, "variant": used[kind]})
            used[kind] += 1
        table[subgoal] = {"true": true, "members": members}
    return table


def planted_terminations(layout: Layout, table: dict[str, dict[str, Any]]) -> list[PlantedTermination]:
    """The K members of every subgoal of `placement`'s table, subgoal by subgoal in
    `MINIGRID_SUBGOALS` order (a table read back from JSON may have its keys sorted)."""
    return [PlantedTermination(subgoal, m, row["kind"], row["variant"], layout)
            for subgoal in sorted(table, key=MINIGRID_SUBGOALS.index)
            for m, row in enumerate(table[subgoal]["members"])]


class PolicyCopy:
    """Another option on the same termination, with a policy of its own: `Subgoal/member-pN`."""

    def __init__(self, termination: Any, copy: int) -> None:
        self.termination, self.copy = termination, copy
        self.subgoal = termination.subgoal
        self.name = f"{termination.name}-p{copy}"

    def holds(self, state: np.ndarray) -> bool:
        return self.termination.holds(state)

    def holds_many(self, states: np.ndarray) -> np.ndarray:
        inner = self.termination
        return inner.holds_many(states) if hasattr(inner, "holds_many") else \
            np.array([inner.holds(s) for s in states], dtype=bool)


def copies(terminations: list[Any], policies: int) -> list[Any]:
    """Each termination followed by `policies` - 1 copies of it (the redundancy control: more
    policies, not a better hypothesis). One policy returns the list as it is."""
    if policies == 1:
        return list(terminations)
    return [t if p == 0 else PolicyCopy(t, p) for t in terminations for p in range(policies)]
