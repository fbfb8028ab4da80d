"""The DQN under every option and the flat baseline: pfrl's DQN and the explorers.

`DQNConfig` holds the settings (`hypcli.options.config`), `make_dqn` builds a pfrl DQN from
them, and `epsilon_greedy` the explorer each option (or the flat DQN) acts with: pfrl's linear
decay, or `RewardHeldEpsilonGreedy`, whose decay waits for the learner's first reward
(`reward_explorer` tells it). `frontier_exploration` is the directed random branch that
`exploration` asks for.
"""

from __future__ import annotations

import contextlib
import functools
from collections.abc import Callable, Iterator
from typing import Any

import numpy as np
import torch

from hypcli.options.config import DQNConfig, check_update_intervals
from hypcli.options.exploration import FrontierExploration, FrontierExplorer
from hypcli.options.frames import Frames
from hypcli.options.pfrl_util import identity, import_pfrl


@functools.cache
def lazy_greedy_dqn_class() -> type:
    """pfrl's DQN, acting in training without a forward pass when epsilon-greedy acts at random.

    pfrl evaluates the Q-network before every epsilon-greedy draw and throws the values away
    when the draw is random (Stable-Baselines3 does not). Here the greedy action is computed
    only when the explorer asks for it. The explorer's random draws are the same and in the
    same order, and the forward pass draws none, so runs are identical to stock pfrl's.
    """
    pfrl = import_pfrl()
    from pfrl.utils.contexts import evaluating

    class LazyGreedyDQN(pfrl.agents.DQN):
        def batch_act(self, batch_obs):
            if not self.training or self.recurrent or len(batch_obs) != 1:
                return super().batch_act(batch_obs)

            def greedy() -> int:
                with torch.no_grad(), evaluating(self.model):
                    values = self._evaluate_model_and_update_recurrent_states(batch_obs)
                return int(values.greedy_actions[0])

            action = self.explorer.select_action(self.t, greedy)
            self.batch_last_obs, self.batch_last_action = list(batch_obs), [action]
            return [action]

    LazyGreedyDQN.__module__, LazyGreedyDQN.__qualname__ = __name__, "LazyGreedyDQN"
    return LazyGreedyDQN


def make_dqn(config: DQNConfig, n_actions: int, frames: Frames):
    """A lazy-greedy pfrl DQN with prioritized replay and linear epsilon decay, fed compact
    states that `frames` turns into the network's input (frames, or tile ids for torso "tiles")."""
    check_update_intervals(config)
    import_pfrl()  # a clear error when the rl extra is missing
    model = frames.q_network(n_actions, config.hidden, config.torso)
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, fused=True)
    replay = frames.replay(config.replay_size)
    explorer = epsilon_greedy(config, n_actions)
    return lazy_greedy_dqn_class()(
        model, optimizer, replay, config.gamma, explorer,
        replay_start_size=config.replay_start_size, minibatch_size=config.batch_size,
        update_interval=config.update_interval, target_update_interval=config.target_update_interval,
        batch_states=frames.batch_states(replay, config.torso), phi=identity)


class RandomAction:
    """A uniform random action from numpy's global generator (which pfrl seeds); picklable."""

    def __init__(self, n_actions: int) -> None:
        self.n_actions = n_actions

    def __call__(self) -> int:
        return int(np.random.randint(self.n_actions))


class RewardHeldEpsilonGreedy:
    """Epsilon-greedy whose linear decay starts only once its learner has been rewarded.

    pfrl's `LinearDecayEpsilonGreedy` decays from the learner's first step. An option whose
    subgoal lies beyond the door spends its exploration while the door is still locked, and is
    nearly greedy, on Q-values that never saw a reward, by the time it could first reach the
    subgoal (docs/decisions.md).
    Here epsilon stays at its start until `rewarded(t)` has been called `rewards_to_start`
    times and then decays over the steps since. The draws are pfrl's: one `np.random.rand()`
    per action.
    """

    def __init__(self, start_epsilon: float, end_epsilon: float, decay_steps: int,
                 random_action_func: Callable[[], int], rewards_to_start: int = 1) -> None:
        self.start_epsilon, self.end_epsilon, self.decay_steps = start_epsilon, end_epsilon, decay_steps
        self.random_action_func = random_action_func
        self.rewards_to_start = rewards_to_start
        self.epsilon = start_epsilon
        self.rewards = 0
        self.rewarded_at: int | None = None

    def rewarded(self, t: int) -> None:
        """The learner was rewarded at its step `t`; the `rewards_to_start`-th call starts the
        decay."""
        self.rewards += 1
        if self.rewarded_at is None and self.rewards >= self.rewards_to_start:
            self.rewarded_at = int(t)

    def compute_epsilon(self, t: int) -> float:
        if self.rewarded_at is None:
            return self.start_epsilon
        t -= self.rewarded_at
        if t > self.decay_steps:
            return self.end_epsilon
        return self.start_epsilon + (self.end_epsilon - self.start_epsilon) * (t / self.decay_steps)

    def select_action(self, t: int, greedy_action_func: Callable[[], int], action_value: Any = None) -> int:
        self.epsilon = self.compute_epsilon(t)
        return self.random_action_func() if np.random.rand() < self.epsilon else greedy_action_func()


def epsilon_greedy(config: DQNConfig, n_actions: int):
    """The DQN config's linear epsilon decay: pfrl's, or with `epsilon_from_reward` one that
    starts at the `epsilon_rewards`-th reward."""
    if config.epsilon_from_reward:
        return RewardHeldEpsilonGreedy(config.epsilon_start, config.epsilon_end,
                                       config.epsilon_decay_steps, RandomAction(n_actions),
                                       config.epsilon_rewards)
    pfrl = import_pfrl()
    return pfrl.explorers.LinearDecayEpsilonGreedy(
        config.epsilon_start, config.epsilon_end, config.epsilon_decay_steps,
        random_action_func=RandomAction(n_actions))


def reward_explorer(explorer: Any, t: int) -> None:
    """Tell a learner's explorer that the learner was rewarded at its step `t`: what starts a
    `RewardHeldEpsilonGreedy`'s decay (pfrl's explorers decay from the first step regardless)."""
    if isinstance(explorer, RewardHeldEpsilonGreedy):
        explorer.rewarded(t)


@contextlib.contextmanager
def random_branch(explorer: Any, random_action: Callable[[], int] | None) -> Iterator[None]:
    """While the block runs, `random_action` (when given) is the explorer's random branch; the
    picklable uniform one is put back after."""
    if random_action is None:
        yield
        return
    uniform, explorer.random_action_func = explorer.random_action_func, random_action
    try:
        yield
    finally:
        explorer.random_action_func = uniform


def act_exploring(agent, obs, random_action: Callable[[], int] | None = None) -> int:
    """A pfrl DQN's `act`, with `random_action` (when given) as its explorer's random branch."""
    with random_branch(agent.explorer, random_action):
        return int(agent.act(obs))


def frontier_exploration(config: DQNConfig, n_actions: int) -> FrontierExploration | None:
    """The directed random branch that `config.exploration` asks for; None for uniform actions."""
    if config.exploration != "frontier":
        return None
    return FrontierExploration(FrontierExplorer(n_actions, config.gamma, seeks_goal=config.explorer_seeks_goal),
                               config.count_over)
