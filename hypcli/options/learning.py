"""How the options of an agent learn their policies: two learners behind one interface.

`SeparateDQNs`: one pfrl DQN per option, which learns only from the steps it takes itself
(each with its own prioritized replay). An option that is rarely run, or run from states where
its subgoal is out of reach, rarely sees its reward.

`IntraOptionDQN`: intra-option Q-learning (Sutton, Precup & Singh, 1999). Every transition
that any skill takes is experience for every option: option o's pseudo-reward and termination
are its own hypothesis evaluated on the next state, so Q_o(s, a) <- 1 if o fires in s', else
gamma * max_a' Q_o(s', a'). Q-learning is off-policy, so this is sound whichever option acted.
A transition from a state where o's hypothesis already holds is not o's experience (o would
have ended there) and is left out of o's loss. Without that, every step taken while a key is
held would teach the key's option that any action earns 1, and drown the few steps that
actually pick the key up. All options share one prioritized replay of compact states (two
22-byte states, the action and two bits per option), and one network: a shared grid torso with one Q-head per option, so one update
trains all options for about the cost of one DQN's update. Each option keeps its own
epsilon schedule over the steps it has run itself.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Protocol

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from hypcli.envs.render import LayoutRenderer
from hypcli.errors import HypError
from hypcli.options.checkpoint import (TorchState, dqn_state, explorer_state, load_dqn_state,
                                       load_explorer_state, load_replay_state, replay_state)
from hypcli.options.config import LEARNING, DQNConfig, check_update_intervals
from hypcli.options.dqn import (act_exploring, epsilon_greedy, make_dqn, random_branch,
                                reward_explorer)
from hypcli.options.frames import Frames, GridFrames
from hypcli.options.networks import grid_of, grid_torso
from hypcli.options.priority_tree import prioritized_replay


class OptionLearner(Protocol):
    """What an option set asks of the learner behind it."""

    def act(self, index: int, state: np.ndarray, explore: bool,
            random_action: Callable[[], int] | None = None) -> int: ...

    def observe(self, index: int, state: np.ndarray, action: int, next_state: np.ndarray,
                holds: np.ndarray, fires: np.ndarray, bonus: float, terminated: bool, cut: bool) -> None: ...

    def state(self) -> dict: ...

    def load_state(self, state: dict) -> None: ...


class SeparateDQNs:
    """One lazy-greedy pfrl DQN per option; option i learns only from its own executions."""

    def __init__(self, config: DQNConfig, n_options: int, n_actions: int, frames: Frames) -> None:
        self.agents = [make_dqn(config, n_actions, frames) for _ in range(n_options)]

    def act(self, index: int, state: np.ndarray, explore: bool,
            random_action: Callable[[], int] | None = None) -> int:
        """pfrl's act; `random_action`, when given, is its explorer's random branch for this step."""
        agent = self.agents[index]
        agent.training = explore
        return act_exploring(agent, state, random_action)

    def observe(self, index: int, state: np.ndarray, action: int, next_state: np.ndarray,
                holds: np.ndarray, fires: np.ndarray, bonus: float, terminated: bool, cut: bool) -> None:
        done = bool(fires[index]) or terminated
        agent = self.agents[index]
        agent.observe(next_state, 1.0 if fires[index] else bonus, done, cut)
        if fires[index]:
            reward_explorer(agent.explorer, agent.t)

    def state(self) -> dict:
        """Every option's DQN as plain data (`hypcli.options.checkpoint.dqn_state`)."""
        return {"agents": [dqn_state(agent) for agent in self.agents]}

    def load_state(self, state: dict) -> None:
        if len(state["agents"]) != len(self.agents):
            raise HypError(f"the snapshot holds {len(state['agents'])} options, not {len(self.agents)}")
        for agent, saved in zip(self.agents, state["agents"]):
            load_dqn_state(agent, saved)


class MultiHeadQ(nn.Module):
    """Frames (N, C, H, W) uint8, or with `tiles` (the renderer's tile pixels) tile-id grids
    (N, cells, cells) -> Q-values (N, options, actions): one torso, a head per option."""

    def __init__(self, n_options: int, n_actions: int, hidden: int, grid: tuple[int, int, int],
                 tiles: np.ndarray | None = None) -> None:
        super().__init__()
        self.n_options, self.n_actions = n_options, n_actions
        self.torso = grid_torso(3, hidden, grid, tiles)
        self.heads = nn.Linear(hidden, n_options * n_actions)

    def forward(self, inputs: torch.Tensor) -> torch.Tensor:
        return self.heads(self.torso(inputs)).view(-1, self.n_options, self.n_actions)


class IntraOptionDQN:
    """Intra-option Q-learning for all options at once (see the module docstring).

    Built from pfrl's parts: its `PrioritizedReplayBuffer` (a transition's priority is its
    largest TD error over the options it teaches, so the rare step that opens the door is
    replayed until every option has learned from it), its epsilon-greedy explorers and its DQN
    loss (Huber, weighted by the importance weights). Updates every `update_interval` transitions after `replay_start_size`; the target network
    is synchronised every `target_update_interval` transitions.
    """

    def __init__(self, config: DQNConfig, n_options: int, n_actions: int, renderer: LayoutRenderer) -> None:
        check_update_intervals(config)
        self.config, self.renderer, self.n_options = config, renderer, n_options
        tiles = renderer.tiles if config.torso == "tiles" else None
        self.model = MultiHeadQ(n_options, n_actions, config.hidden, grid_of(renderer), tiles)
        self._inputs = renderer.render if tiles is None else renderer.tile_ids
        self.target = copy.deepcopy(self.model).requires_grad_(False)
        self.optimizer = torch.optim.Adam(self.model.parameters(), lr=config.lr, fused=True)
        self.replay = prioritized_replay(config.replay_size)
        self.explorers = [epsilon_greedy(config, n_actions) for _ in range(n_options)]
        self.option_steps = np.zeros(n_options, dtype=np.int64)
        self.transitions = 0

    def _frames(self, states: np.ndarray) -> torch.Tensor:
        """What the network reads for a batch of states: frames, or tile-id grids."""
        return torch.from_numpy(self._inputs(states))

    def greedy(self, index: int, state: np.ndarray) -> int:
        with torch.no_grad():
            return int(self.model(self._frames(np.asarray(state)[None]))[0, index].argmax())

    def act(self, index: int, state: np.ndarray, explore: bool,
            random_action: Callable[[], int] | None = None) -> int:
        """Greedy, or (exploring) epsilon-greedy on the option's own schedule, whose random
        branch is `random_action` when given (a directed explorer) or a uniform action."""
        if not explore:
            return self.greedy(index, state)
        explorer = self.explorers[index]
        with random_branch(explorer, random_action):
            return int(explorer.select_action(int(self.option_steps[index]), lambda: self.greedy(index, state)))

    def observe(self, index: int, state: np.ndarray, action: int, next_state: np.ndarray,
                holds: np.ndarray, fires: np.ndarray, bonus: float, terminated: bool, cut: bool) -> None:
        self.replay.append(state=np.array(state, dtype=np.int16), action=int(action), reward=float(bonus),
                           next_state=np.array(next_state, dtype=np.int16), is_state_terminal=terminated,
                           holds=np.array(holds, dtype=bool), fires=np.array(fires, dtype=bool))
        self.option_steps[index] += 1
        self.transitions += 1
        for j in np.flatnonzero(np.asarray(fires) & ~np.asarray(holds)):  # the options this step rewarded
            reward_explorer(self.explorers[j], self.option_steps[j])
        cfg = self.config
        if len(self.replay) >= cfg.replay_start_size and self.transitions % cfg.update_interval == 0:
            self.update()
        if self.transitions % cfg.target_update_interval == 0:
            self.target.load_state_dict(self.model.state_dict())

    def td_errors(self, batch: list[dict]) -> tuple[torch.Tensor, torch.Tensor]:
        """TD errors (batch, options), and which of them count: the options whose hypothesis
        did not already hold in the transition's first state."""
        states = np.stack([t["state"] for t in batch])
        next_states = np.stack([t["next_state"] for t in batch])
        actions = torch.tensor([t["action"] for t in batch])
        fires = torch.from_numpy(np.stack([t["fires"] for t in batch]))
        counts = ~torch.from_numpy(np.stack([t["holds"] for t in batch]))
        terminal = torch.tensor([t["is_state_terminal"] for t in batch])
        bonus = torch.tensor([t["reward"] for t in batch], dtype=torch.float32)
        inputs = self._frames(np.concatenate([states, next_states]))  # one render for both halves
        q = self.model(inputs[:len(batch)])
        q_taken = q.gather(2, actions.view(-1, 1, 1).expand(-1, self.n_options, 1)).squeeze(2)
        with torch.no_grad():
            next_max = self.target(inputs[len(batch):]).max(dim=2).values
        done = fires | terminal[:, None]
        reward = torch.where(fires, 1.0, bonus[:, None])
        target = reward + self.config.gamma * (~done).float() * next_max
        return q_taken - target, counts

    def update(self) -> None:
        batch = [episode[0] for episode in self.replay.sample(self.config.batch_size)]
        errors, counts = self.td_errors(batch)
        self.replay.update_errors((errors.detach().abs() * counts).max(dim=1).values.tolist())
        weights = torch.tensor([t["weight"] for t in batch], dtype=torch.float32)
        huber = F.smooth_l1_loss(errors, torch.zeros_like(errors), reduction="none")
        loss = (huber * counts * weights[:, None]).sum() / counts.sum().clamp(min=1)
        self.optimizer.zero_grad()
        loss.backward()
        self.optimizer.step()

    def state(self) -> dict:
        """Networks, optimizer, step counts, explorers and the shared replay, as plain data."""
        return {"model": TorchState(self.model.state_dict()), "target": TorchState(self.target.state_dict()),
                "optimizer": TorchState(self.optimizer.state_dict()), "option_steps": self.option_steps,
                "transitions": self.transitions, "explorers": [explorer_state(e) for e in self.explorers],
                "replay": replay_state(self.replay)}

    def load_state(self, state: dict) -> None:
        if state["option_steps"].shape != self.option_steps.shape:
            raise HypError(f"the snapshot holds {len(state['option_steps'])} options, not {self.n_options}")
        self.model.load_state_dict(state["model"])
        self.target.load_state_dict(state["target"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.option_steps, self.transitions = state["option_steps"].copy(), state["transitions"]
        for explorer, saved in zip(self.explorers, state["explorers"]):
            load_explorer_state(explorer, saved)
        load_replay_state(self.replay, state["replay"])


def make_learner(learning: str, config: DQNConfig, n_options: int, n_actions: int, frames: Frames) -> OptionLearner:
    """The learner named `learning`; intra-option learning needs DoorMultiKey's rendered states."""
    if learning == "intra":
        if not isinstance(frames, GridFrames):
            raise HypError("intra-option learning needs DoorMultiKey states; use 'separate'")
        return IntraOptionDQN(config, n_options, n_actions, frames.renderer)
    if learning == "separate":
        return SeparateDQNs(config, n_options, n_actions, frames)
    raise HypError(f"unknown option learning '{learning}'; choose one of {', '.join(LEARNING)}")
