"""Options: hypotheses as terminations, DQN policies on their pseudo-rewards, a timeout.

One core for both domains. The env hands out compact states (DoorMultiKey's 22-byte vector,
or a handle into Montezuma's frame store); a domain's `Frames` adapter builds the DQN's
network and replay and turns states into frames inside pfrl, so the replay keeps states, not
frames (`hypcli.options.frames`).
"""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from hypcli.atomic import atomic_path
from hypcli.errors import HypError
from hypcli.options.checkpoint import (byte_keys_state, frontier_state, load_byte_keys, load_frontier_state,
                                       read_archive, write_archive)
from hypcli.options.dqn import DQNConfig, frontier_exploration
from hypcli.options.exploration import count_key
from hypcli.options.frames import Frames, GridFrames
from hypcli.options.learning import make_learner
from hypcli.options.termination import AllHold, Termination
from hypcli.progress import OnProgress

SNAPSHOT, SNAPSHOT_KIND = "options.zip", "options"
"""The file of an options snapshot, beside `options.json`, and what its archive says it holds."""


class OptionEnv(Protocol):
    """The env an option runs in: gymnasium's reset and step, and the compact state."""

    def reset(self) -> Any: ...

    def step(self, action: int) -> tuple[Any, float, bool, bool, dict[str, Any]]: ...

    def get_state(self) -> Any: ...


@dataclass
class Execution:
    """What one run of a skill did."""

    steps: int
    task_reward: float
    fired: bool          # the hypothesis said the subgoal holds
    task_terminated: bool
    task_truncated: bool
    state: Any = field(repr=False)
    info: dict[str, Any] = field(default_factory=dict, repr=False)  # the env's, at the last step


class OptionSet:
    """The options of one agent: their terminations, the learner of their policies, a timeout.

    `execute(i, ...)` runs option i until its hypothesis fires, the timeout, the task's end or
    `max_steps`. Every step is shown to the learner with every option's termination on the
    next state, so an intra-option learner trains all options from it (see `learning`).

    With `count_bonus` b > 0, a step into a state seen n times before earns every option
    whose hypothesis does not fire there a pseudo-reward b / sqrt(n + 1) (the authors' count
    bonus; they use b = 1e-4). With `count_over="frame"` states are counted by their compact
    vector, which names exactly one frame, so this is a count of distinct observations; with
    "pose" only the agent's cell, direction, carried key and door state are counted, so
    moving a key elsewhere does not make a pose new again.

    With `exploration="frontier"`, the random branch of an
    exploring option's epsilon-greedy asks a `FrontierExplorer` over the same counted states
    instead of drawing uniformly; every step, whichever option took it, teaches the explorer.
    """

    all_hold: AllHold | None = None

    def __init__(self, terminations: list[Termination], dqn_config: DQNConfig, n_actions: int,
                 frames: Frames, timeout: int, learning: str = "intra") -> None:
        counts_poses = dqn_config.exploration == "frontier" or (dqn_config.count_bonus and dqn_config.count_over == "pose")
        if counts_poses and not isinstance(frames, GridFrames):
            raise HypError("frontier exploration and pose counts read DoorMultiKey's compact states; "
                           "use exploration 'uniform' and count_over 'frame' in this domain")
        self.terminations, self.timeout, self.n_actions, self.learning = terminations, timeout, n_actions, learning
        self.learner = make_learner(learning, dqn_config, len(terminations), n_actions, frames)
        self.options = [Option(self, i) for i in range(len(terminations))]
        self.count_bonus, self.count_over = dqn_config.count_bonus, dqn_config.count_over
        self.visits: dict[bytes, int] = {}
        self.exploration = frontier_exploration(dqn_config, n_actions)

    def __len__(self) -> int:
        return len(self.terminations)

    def fires(self, state: np.ndarray) -> np.ndarray:
        """Which options' hypotheses say their subgoal holds in `state`."""
        if self.all_hold is None:  # built on first use: option sets pickled without one get one too
            self.all_hold = AllHold(self.terminations)
        return self.all_hold(state)

    def execute(self, index: int, env: OptionEnv, state: Any, learn: bool,
                max_steps: int | None = None, eval_epsilon: float = 0.0,
                rng: np.random.Generator | None = None) -> Execution:
        """Run option `index` from `state`. Learning, the step's pseudo-reward for each option is
        1 when its hypothesis fires on the next state (a terminal transition), else 0; a
        timeout is an episode cut, not a terminal."""
        limit = self.timeout if max_steps is None else min(self.timeout, max_steps)
        steps, task_reward = 0, 0.0
        holds = self.fires(state)
        explores = learn and self.exploration is not None
        while True:
            if not learn and rng is not None and rng.random() < eval_epsilon:
                action = int(rng.integers(self.n_actions))
            elif explores:
                action = self.learner.act(index, state, explore=True,
                                          random_action=self.exploration.random_action(state))
            else:
                action = self.learner.act(index, state, explore=learn)
            _, reward, terminated, truncated, info = env.step(action)
            steps += 1
            task_reward += float(reward)
            next_state = env.get_state()
            fires = self.fires(next_state)
            cut = steps >= limit or truncated
            if learn:
                if explores:
                    self.exploration.observe(state, action, next_state, bool(terminated))
                bonus = self.bonus(next_state) if self.count_bonus else 0.0
                self.learner.observe(index, state, action, next_state, holds, fires, bonus,
                                     bool(terminated), cut)
            state, holds = next_state, fires
            if fires[index] or terminated or cut:
                return Execution(steps, task_reward, bool(fires[index]), bool(terminated), bool(truncated),
                                 state, info)

    def bonus(self, state: np.ndarray) -> float:
        """Count `state` as visited once more; its exploration bonus b / sqrt(n + 1)."""
        key = count_key(state, self.count_over)
        n = self.visits.get(key, 0)
        self.visits[key] = n + 1
        return self.count_bonus / float(np.sqrt(n + 1))

    def state(self) -> dict:
        """The learner's state, the visit counts and the frontier explorer's table, as plain data
        (`hypcli.options.checkpoint`)."""
        return {"learner": self.learner.state(), "visits": byte_keys_state(self.visits),
                "explorer": frontier_state(self.exploration.explorer) if self.exploration is not None else None}

    def load_state(self, state: dict) -> None:
        """Put `state()` back into an option set built with the same settings."""
        if (state["explorer"] is None) != (self.exploration is None):
            raise HypError("the saved options explored otherwise than these (frontier or uniform); "
                           "give the exploration they were trained with")
        self.learner.load_state(state["learner"])
        self.visits = load_byte_keys(state["visits"])
        if self.exploration is not None:
            load_frontier_state(self.exploration.explorer, state["explorer"])

    def save(self, directory: Path, env_steps: int = 0) -> None:
        """`options.json`, which names the options, their learner and the env steps spent
        training them, and `SNAPSHOT`, their full state (weights, optimizer, step counts,
        explorers, replay, visit counts)."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        write_archive(directory / SNAPSHOT, SNAPSHOT_KIND, self.state())
        index = {"learning": self.learning, "env_steps": env_steps, "timeout": self.timeout,
                 "options": [{"index": i, "name": o.name, "subgoal": o.termination.subgoal}
                             for i, o in enumerate(self.options)]}
        with atomic_path(directory / "options.json") as tmp:
            tmp.write_text(json.dumps(index, indent=1))

    def load(self, directory: Path) -> int:
        """Load a snapshot saved by `save`; the options and learner must match. Returns the env
        steps its training took, which count against an agent's budget.

        The step counts come back, so exploration goes on from where training left it instead
        of restarting at epsilon 1, and so does the replay, so the options keep their successes.
        """
        directory = Path(directory)
        path = directory / "options.json"
        if not path.is_file():
            raise HypError(f"{directory} holds no options (no options.json)")
        index = json.loads(path.read_text())
        names = [row["name"] for row in index["options"]]
        if names != [o.name for o in self.options]:
            raise HypError(f"the options in {directory} ({', '.join(names)}) do not match "
                           f"({', '.join(o.name for o in self.options)})")
        if index["learning"] != self.learning:
            raise HypError(f"the options in {directory} learned with '{index['learning']}', not '{self.learning}'")
        if index.get("timeout") != self.timeout:
            raise HypError(f"the options in {directory} were trained with timeout "
                           f"{index.get('timeout')}, not {self.timeout}; pass --timeout "
                           f"{index.get('timeout')}")
        if not (directory / SNAPSHOT).is_file():
            raise HypError(f"{directory} holds options in an older snapshot format (no {SNAPSHOT}); "
                           "train them again with `hyp train-options`")
        self.load_state(read_archive(directory / SNAPSHOT, SNAPSHOT_KIND))
        return int(index["env_steps"])


class Option:
    """One option of an `OptionSet`: its termination, executed by the set's learner."""

    def __init__(self, option_set: OptionSet, index: int) -> None:
        self.option_set, self.index = option_set, index
        self.termination = option_set.terminations[index]

    @property
    def name(self) -> str:
        return self.termination.name

    def execute(self, env: OptionEnv, state: Any, learn: bool, max_steps: int | None = None,
                eval_epsilon: float = 0.0, rng: np.random.Generator | None = None) -> Execution:
        return self.option_set.execute(self.index, env, state, learn, max_steps, eval_epsilon, rng)

    def learn(self, env: OptionEnv, steps: int, start: Callable[[OptionEnv], Any] | None = None,
              whole_episodes: bool = False, progress: OnProgress | None = None) -> list[Execution]:
        """Learning executions for `steps` env steps, each from `start(env)` (default: a reset).
        The last one is cut at the budget, or with `whole_episodes` runs to its end.
        `progress` is told the env steps of each execution."""
        done, runs = 0, []
        while done < steps:
            state = start(env) if start is not None else reset_state(env)
            runs.append(self.execute(env, state, learn=True,
                                     max_steps=None if whole_episodes else steps - done))
            done += runs[-1].steps
            if progress is not None:
                progress(runs[-1].steps)
        return runs

    def evaluate(self, env: OptionEnv, episodes: int, epsilon: float,
                 rng: np.random.Generator) -> list[Execution]:
        """`episodes` executions from the start state, epsilon-greedy (a greedy policy in a
        deterministic task would repeat one trajectory)."""
        return [self.execute(env, reset_state(env), learn=False, eval_epsilon=epsilon, rng=rng)
                for _ in range(episodes)]


def reset_state(env: OptionEnv) -> Any:
    """Reset the env; its start state."""
    env.reset()
    return env.get_state()
