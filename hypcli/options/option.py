"""An option: a hypothesis as termination, a pfrl DQN policy on its pseudo-reward, a timeout.

The DQN observes compact states; `RenderStates` turns them into frames inside pfrl, so its
`PrioritizedReplayBuffer` keeps two 22-byte vectors per transition instead of two frames.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.render import LayoutRenderer
from hypcli.errors import HypError
from hypcli.options.networks import grid_of, q_network
from hypcli.options.pfrl_util import RenderStates, import_pfrl
from hypcli.options.termination import Termination


@dataclass
class DQNConfig:
    """pfrl DQN settings; the defaults are the paper's MiniGrid preset but for one deviation.

    The paper's target-update interval of 10 is not a multiple of the update interval 4,
    which pfrl requires. The nearest legal value, 8, is not sound here: so short an
    interval makes the greedy policy flip between nearly equal Q-values from one update to
    the next. Measured chain success (CollectRedKey -> OpenRedDoor -> GoToGoal, ground-truth
    options, 6x6 task 3, 2000 steps each, 4 seeds): 2 of 4 seeds failed at 8, 1 of 4 at 40,
    none at 200 (0.88-1.00). So the default is 200. Montezuma keeps 8 (not re-measured there).
    """

    lr: float = 2.5e-4
    gamma: float = 0.9
    batch_size: int = 32
    update_interval: int = 4
    target_update_interval: int = 200
    replay_size: int = 100_000
    replay_start_size: int = 1_000
    epsilon_start: float = 1.0
    epsilon_end: float = 0.01
    epsilon_decay_steps: int = 8_000
    hidden: int = 128

    @classmethod
    def preset(cls, domain: str) -> DQNConfig:
        """The paper's presets: MiniGrid decays epsilon over 8e3 steps, Montezuma over 4e5 (and
        keeps the target interval 8 its results were measured with)."""
        if domain == "montezuma":
            return cls(epsilon_decay_steps=400_000, target_update_interval=8)
        return cls()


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

    return LazyGreedyDQN


def make_dqn(config: DQNConfig, n_actions: int, renderer: LayoutRenderer):
    """A pfrl DQN with prioritized replay and linear epsilon decay, fed compact states."""
    if config.target_update_interval % config.update_interval:
        raise HypError(f"target update interval {config.target_update_interval} must be a multiple of "
                       f"the update interval {config.update_interval} (pfrl requires it)")
    pfrl = import_pfrl()
    model = q_network(n_actions, hidden=config.hidden, grid=grid_of(renderer))
    optimizer = torch.optim.Adam(model.parameters(), lr=config.lr, fused=True)
    replay = pfrl.replay_buffers.PrioritizedReplayBuffer(capacity=config.replay_size)
    explorer = pfrl.explorers.LinearDecayEpsilonGreedy(
        config.epsilon_start, config.epsilon_end, config.epsilon_decay_steps,
        random_action_func=lambda: int(np.random.randint(n_actions)))
    return lazy_greedy_dqn_class()(
        model, optimizer, replay, config.gamma, explorer,
        replay_start_size=config.replay_start_size, minibatch_size=config.batch_size,
        update_interval=config.update_interval, target_update_interval=config.target_update_interval,
        batch_states=RenderStates(renderer))


@dataclass
class Execution:
    """What one run of an option did."""

    steps: int
    task_reward: float
    fired: bool          # the hypothesis said the subgoal holds
    task_terminated: bool
    task_truncated: bool
    state: np.ndarray = field(repr=False)


class Option:
    """Termination + DQN + timeout. `execute` runs it in an env until it ends."""

    def __init__(self, termination: Termination, dqn_config: DQNConfig, n_actions: int,
                 renderer: LayoutRenderer, timeout: int) -> None:
        self.termination, self.timeout, self.n_actions = termination, timeout, n_actions
        self.agent = make_dqn(dqn_config, n_actions, renderer)

    @property
    def name(self) -> str:
        return self.termination.name

    def execute(self, env: DoorMultiKeyEnv, state: np.ndarray, learn: bool, max_steps: int | None = None,
                eval_epsilon: float = 0.0, rng: np.random.Generator | None = None) -> Execution:
        """Act from `state` until the hypothesis fires, the timeout, the task's end or `max_steps`.

        Learning, the DQN gets pseudo-reward 1 when the hypothesis fires (a terminal
        transition), else 0; a timeout is an episode cut, not a terminal.
        """
        self.agent.training = learn
        limit = self.timeout if max_steps is None else min(self.timeout, max_steps)
        steps, task_reward = 0, 0.0
        while True:
            if not learn and rng is not None and rng.random() < eval_epsilon:
                action = int(rng.integers(self.n_actions))
            else:
                action = int(self.agent.act(state))
            _, reward, terminated, truncated, _ = env.step(action)
            steps += 1
            task_reward += float(reward)
            state = env.get_state()
            fired = self.termination.holds(state)
            cut = steps >= limit or truncated
            done = fired or terminated
            self.agent.observe(state, float(fired), done, cut)
            if done or cut:
                return Execution(steps, task_reward, fired, bool(terminated), bool(truncated), state)

    def save(self, directory: Path, snapshot: bool = False) -> None:
        """Weights and optimizer; `snapshot` adds step counters and replay, for resuming."""
        (self.agent.save_snapshot if snapshot else self.agent.save)(str(directory))

    def load(self, directory: Path, snapshot: bool = False) -> None:
        (self.agent.load_snapshot if snapshot else self.agent.load)(str(directory))
