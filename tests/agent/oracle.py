"""A planning skill for tests: walks the shortest path to a subgoal (BFS over compact states).

It isolates the controller from option learning: with these skills, PPO over options only
has to learn which skill to call in which state. Each skill may only move and use its own
interaction (pickup for keys, toggle for the door, none for the goal), so reaching the goal
needs the sequence CollectRedKey -> OpenRedDoor -> GoToGoal, and picking up another key
first is a dead end (no skill can drop it).
"""

from __future__ import annotations

from collections import deque

import numpy as np

from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.predicates import predicate_table
from hypcli.options.option import Execution


class PlannerSkill:
    def __init__(self, subgoal: str, env: DoorMultiKeyEnv, timeout: int = 20) -> None:
        self.subgoal, self.name, self.timeout = subgoal, f"{subgoal}/planner", timeout
        self.scratch = DoorMultiKeyEnv(task_seed=env.layout.task_seed, size=env.layout.size)
        self.scratch.reset()
        interaction = {"OpenRedDoor": [5], "GoToGoal": []}.get(subgoal, [3])
        self.actions = [0, 1, 2, *interaction]
        self._plans: dict[bytes, list[int]] = {}

    def _plan(self, state: np.ndarray) -> list[int]:
        start = state.tobytes()
        if start not in self._plans:
            self._plans[start] = self._search(state)
        return self._plans[start]

    def _search(self, state: np.ndarray) -> list[int]:
        start = state.tobytes()
        parents: dict[bytes, tuple[bytes, int] | None] = {start: None}
        todo = deque([state])
        while todo:
            s = todo.popleft()
            for action in self.actions:
                self.scratch.set_state(s)
                self.scratch.step_count = 0
                _, _, terminated, _, _ = self.scratch.step(action)
                nxt = self.scratch.get_state()
                key = nxt.tobytes()
                if key in parents:
                    continue
                parents[key] = (s.tobytes(), action)
                if predicate_table(nxt[None], self.scratch.layout)[self.subgoal][0]:
                    plan = []
                    while parents[key] is not None:
                        key, a = parents[key]
                        plan.append(a)
                    return plan[::-1]
                if not terminated:
                    todo.append(nxt)
        return []

    def execute(self, env: DoorMultiKeyEnv, state: np.ndarray, learn: bool,
                max_steps: int | None = None) -> Execution:
        plan = self._plan(state)[: self.timeout] or [6]
        steps, total = 0, 0.0
        for action in plan[: max_steps or len(plan)]:
            _, reward, terminated, truncated, _ = env.step(action)
            steps, total = steps + 1, total + float(reward)
            if terminated or truncated:
                break
        final = env.get_state()
        fired = bool(predicate_table(final[None], env.layout)[self.subgoal][0])
        return Execution(steps, total, fired, bool(terminated), bool(truncated), final)
