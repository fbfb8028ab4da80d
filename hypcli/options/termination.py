"""Termination conditions of options: a hypothesis (one classifier member) or the ground truth.

A termination maps a compact state to "the subgoal holds here". Classifier answers are
memoised per state: a frame is an exact function of the state, so each distinct state of a
task is classified once, with all members of all subgoals in one forward pass.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from hypcli.envs.doormultikey import Layout
from hypcli.envs.predicates import MINIGRID_SUBGOALS, predicate_table
from hypcli.envs.render import LayoutRenderer
from hypcli.errors import HypError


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
    """All members' probabilities for every subgoal of a classifier run, memoised by state."""

    def __init__(self, run: Any, renderer: LayoutRenderer) -> None:
        self.run, self.renderer = run, renderer
        self.subgoals: tuple[str, ...] = tuple(run.subgoals)
        self._memo: dict[bytes, np.ndarray] = {}

    def probabilities(self, state: np.ndarray) -> np.ndarray:
        """(n_subgoals, k) probabilities that each member gives the state."""
        key = np.asarray(state, dtype=np.int16).tobytes()
        found = self._memo.get(key)
        if found is None:
            frames = self.renderer.render(np.asarray(state)[None])
            table = self.run.predict_all(frames)
            found = np.stack([np.asarray(table[s])[0] for s in self.subgoals])
            self._memo[key] = found
        return found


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


def perfect_terminations(layout: Layout, subgoals: tuple[str, ...] = MINIGRID_SUBGOALS
                         ) -> list[Termination]:
    """One ground-truth termination per subgoal."""
    return [PredicateTermination(s, layout) for s in subgoals]


def classifier_terminations(run: Any, renderer: LayoutRenderer, subgoals: tuple[str, ...] | None = None
                            ) -> list[Termination]:
    """One termination per member per subgoal of a minigrid classifier run (k x subgoals)."""
    if run.domain != "minigrid":
        raise HypError(f"the classifier run is for domain '{run.domain}', not minigrid")
    cache = ClassifierCache(run, renderer)
    wanted = tuple(run.subgoals) if subgoals is None else subgoals
    return [ClassifierTermination(cache, s, m) for s in wanted for m in range(int(run.k))]
