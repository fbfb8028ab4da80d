"""Termination conditions of options: a hypothesis (one classifier member) or the ground truth.

A termination maps a compact state to "the subgoal holds here". All members of all subgoals
of a classifier run answer in one forward pass on the state's frames. Where states repeat
(DoorMultiKey: a frame is an exact function of the state), answers are memoised per state, so
each distinct state of a task is classified once.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from hypcli.envs.layout import Layout
from hypcli.envs.predicates import MINIGRID_SUBGOALS, predicate_table
from hypcli.errors import HypError
from hypcli.options.frames import Frames


class Termination(Protocol):
    """When an option ends: `holds(state)` for a compact state of the option's task."""

    name: str
    subgoal: str

    def holds(self, state: np.ndarray) -> bool: ...


class PredicateTermination:
    """The ground-truth predicate of a subgoal: the `perfect` option's hypothesis."""

    def __init__(self, subgoal: str, layout: Layout) -> None:
        if subgoal not in MINIGRID_SUBGOALS:
            raise HypError(f"unknown subgoal '{subgoal}'; known: {', '.join(MINIGRID_SUBGOALS)}")
        self.subgoal, self.layout = subgoal, layout
        self.name = f"{subgoal}/perfect"

    def holds(self, state: np.ndarray) -> bool:
        return bool(predicate_table(state[None], self.layout)[self.subgoal][0])


class ClassifierCache:
    """All members' probabilities for every subgoal of a classifier run, memoised by state
    where the states repeat."""

    def __init__(self, run: Any, frames: Frames) -> None:
        self.run, self.frames = run, frames
        self.subgoals: tuple[str, ...] = tuple(run.subgoals)
        self._memo: dict[bytes, np.ndarray] | None = {} if frames.states_repeat else None

    def probabilities(self, state: Any) -> np.ndarray:
        """(n_subgoals, k) probabilities that each member gives the state."""
        if self._memo is None:
            return self._classify(state)
        key = np.asarray(state, dtype=np.int16).tobytes()
        found = self._memo.get(key)
        if found is None:
            found = self._memo[key] = self._classify(state)
        return found

    def _classify(self, state: Any) -> np.ndarray:
        table = self.run.predict_all(self.frames.render(np.asarray(state)[None]))
        return np.stack([np.asarray(table[s])[0] for s in self.subgoals])


class ClassifierTermination:
    """Member `member` of a classifier run's ensemble for `subgoal`: fires above `threshold`."""

    def __init__(self, cache: ClassifierCache, subgoal: str, member: int, threshold: float = 0.5) -> None:
        if subgoal not in cache.subgoals:
            raise HypError(f"the classifier run has no subgoal '{subgoal}' "
                           f"(it has {', '.join(cache.subgoals)})")
        if not 0 <= member < int(cache.run.k):
            raise HypError(f"member {member} out of range: the run has {cache.run.k} per subgoal")
        self.cache, self.subgoal, self.member, self.threshold = cache, subgoal, member, threshold
        self._row = cache.subgoals.index(subgoal)
        self.name = f"{subgoal}/m{member}"

    def holds(self, state: np.ndarray) -> bool:
        return bool(self.cache.probabilities(state)[self._row, self.member] > self.threshold)


class AllHold:
    """Every termination's answer on one state, (n,) bool, as `[t.holds(state) for t in
    terminations]` gives it, in one call: the members of one classifier run compare one
    memoised row of probabilities with their thresholds, ground-truth predicates read one
    predicate table, and any other mix asks each termination in turn."""

    def __init__(self, terminations: list[Termination]) -> None:
        self.terminations = terminations
        self.cache: ClassifierCache | None = None
        self.layout: Layout | None = None
        if terminations and all(isinstance(t, ClassifierTermination) for t in terminations) \
                and len({id(t.cache) for t in terminations}) == 1:
            self.cache = terminations[0].cache
            self.rows = np.array([t._row for t in terminations])
            self.members = np.array([t.member for t in terminations])
            self.thresholds = np.array([t.threshold for t in terminations])
        elif terminations and all(isinstance(t, PredicateTermination) for t in terminations) \
                and len({id(t.layout) for t in terminations}) == 1:
            self.layout = terminations[0].layout
            self.subgoals = [t.subgoal for t in terminations]

    def __call__(self, state: np.ndarray) -> np.ndarray:
        if self.cache is not None:
            return self.cache.probabilities(state)[self.rows, self.members] > self.thresholds
        if self.layout is not None:
            table = predicate_table(state[None], self.layout)
            return np.array([table[s][0] for s in self.subgoals], dtype=bool)
        return np.fromiter((t.holds(state) for t in self.terminations), dtype=bool,
                           count=len(self.terminations))


def perfect_terminations(layout: Layout, subgoals: tuple[str, ...] = MINIGRID_SUBGOALS
                         ) -> list[Termination]:
    """One ground-truth termination per subgoal."""
    return [PredicateTermination(s, layout) for s in subgoals]


def classifier_terminations(run: Any, frames: Frames, subgoals: tuple[str, ...] | None = None,
                            members: tuple[int, ...] | None = None, domain: str = "minigrid"
                            ) -> list[Termination]:
    """One termination per member per subgoal of a `domain` classifier run (k x subgoals, or
    only the given `members` of each subgoal)."""
    if run.domain != domain:
        raise HypError(f"the classifier run is for domain '{run.domain}', not {domain}")
    cache = ClassifierCache(run, frames)
    wanted = tuple(run.subgoals) if subgoals is None else subgoals
    chosen = tuple(range(int(run.k))) if members is None else members
    return [ClassifierTermination(cache, s, m) for s in wanted for m in chosen]
