"""The frontier explorer: untried actions first, then the way to the nearest untried one."""

from __future__ import annotations

import numpy as np
import pytest

from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.errors import HypError
from hypcli.options import DQNConfig, OptionSet, PredicateTermination
from hypcli.options.dqn import frontier_exploration
from hypcli.options.exploration import FrontierExploration, FrontierExplorer
from hypcli.options.frames import GridFrames
from hypcli.options.pfrl_util import import_pfrl


def test_every_action_is_tried_once_before_any_twice() -> None:
    np.random.seed(0)
    explorer = FrontierExplorer(n_actions=7)
    taken = []
    for _ in range(7):
        action = explorer.act(b"cell")
        explorer.observe(b"cell", action, b"cell")  # nothing happens: the cell stays the same
        taken.append(action)
    assert sorted(taken) == list(range(7))


def test_a_sweep_leads_down_the_corridor_to_the_untried_action() -> None:
    """Cells 0..4 in a row, actions 0 (left) and 1 (right); everything has been tried except
    'right' in cell 4. From cell 0 the explorer heads right, and the values fall by gamma per
    step of distance from the untried pair."""
    explorer = FrontierExplorer(n_actions=2, gamma=0.5, sweeps=10, sweep_every=10**9)
    cells = [bytes([i]) for i in range(5)]
    for i in range(5):
        explorer.observe(cells[i], 0, cells[max(i - 1, 0)])
        if i < 4:
            explorer.observe(cells[i], 1, cells[i + 1])
    explorer.sweep()
    assert explorer.act(cells[0]) == 1
    rights = [explorer.values[explorer.index[c], 1] for c in cells]
    assert rights == pytest.approx([0.5 ** 4, 0.5 ** 3, 0.5 ** 2, 0.5, 1.0])


def test_a_step_that_ended_the_episode_is_worth_one_when_seeking_the_goal_and_zero_otherwise() -> None:
    """Cells 0..4 in a row, every pair tried; 'right' in cell 4 ends the episode. The state it
    ends in is never acted from, so a goal-seeking explorer still sees untried actions there and
    heads right from cell 0; without seeking, nothing is left to explore and every value is 0."""
    for seeks_goal in (True, False):
        explorer = FrontierExplorer(n_actions=2, gamma=0.5, sweeps=10, sweep_every=10**9, seeks_goal=seeks_goal)
        cells = [bytes([i]) for i in range(5)]
        for i in range(5):
            explorer.observe(cells[i], 0, cells[max(i - 1, 0)])
            explorer.observe(cells[i], 1, cells[i + 1] if i < 4 else b"end", ended=i == 4)
        explorer.sweep()
        rights = [explorer.values[explorer.index[c], 1] for c in cells]
        if seeks_goal:
            assert explorer.act(cells[0]) == 1 and rights == pytest.approx([0.5 ** 5, 0.5 ** 4, 0.5 ** 3, 0.5 ** 2, 0.5])
        else:  # 0 at the end; elsewhere what is left decays by gamma per sweep
            assert rights[4] == 0.0 and explorer.values[:5].max() <= 0.5 ** 10


def explorer_alone(seeks_goal: bool, task: int, steps: int = 8000) -> float:
    """Mean reward of the last 10% of episodes of an agent that acts only by the frontier explorer
    (no learning at all), on a 6x6 DoorMultiKey."""
    np.random.seed(0)
    env = DoorMultiKeyEnv(task_seed=task, size=6)
    explorer = FrontierExploration(FrontierExplorer(7, 0.9, seeks_goal=seeks_goal), "pose")
    env.reset(seed=0)
    state, ends = env.get_state(), []
    for step in range(steps):
        action = explorer.random_action(state)()
        _, reward, terminated, truncated, _ = env.step(action)
        explorer.observe(state, action, env.get_state(), terminated)
        state = env.get_state()
        if terminated or truncated:
            ends.append((step, reward))
            env.reset()
            state = env.get_state()
    return float(np.mean([r for step, r in ends if step >= 0.9 * steps] or [0.0]))


@pytest.mark.parametrize("task", [3, 4])
def test_the_goal_seeking_explorer_alone_solves_a_task_and_the_plain_one_does_not(task: int) -> None:
    """Measured 0.985 / 0.972 with `seeks_goal` and 0.0 without (tasks 3 / 4, seed 0): the
    explorer's own table plans to the goal, with no reward, network or termination involved."""
    assert explorer_alone(True, task) > 0.9
    assert explorer_alone(False, task) < 0.2
    assert frontier_exploration(DQNConfig(explorer_seeks_goal=False), 7).explorer.seeks_goal is False


def poses_covered(exploration: str, steps: int, learning: str = "intra") -> int:
    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=3)
    env.reset(seed=3)
    terms = [PredicateTermination("OpenRedDoor", env.layout)]
    config = DQNConfig(epsilon_start=1.0, epsilon_end=1.0, exploration=exploration, count_over="pose",
                       replay_start_size=10**5)
    options = OptionSet(terms, config, 7, GridFrames(env.renderer), timeout=steps, learning=learning)
    seen = set()
    execute = options.execute
    options.fires = lambda state: seen.add(state[:5].tobytes()) or np.zeros(1, dtype=bool)
    execute(0, env, env.get_state(), learn=True)
    return len(seen)


@pytest.mark.parametrize("learning", ["intra", "separate"])
def test_frontier_exploration_covers_more_poses_than_uniform_actions(learning: str) -> None:
    """Always exploring, 400 steps from task 3's start: the frontier explorer reaches more
    distinct (cell, direction, carried key, door) poses than uniform random actions do."""
    frontier, uniform = poses_covered("frontier", 400, learning), poses_covered("uniform", 400, learning)
    assert frontier > 1.4 * uniform


def test_an_unknown_exploration_is_refused() -> None:
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    terms = [PredicateTermination("GoToGoal", env.layout)]
    with pytest.raises(HypError, match="exploration 'curious'"):
        OptionSet(terms, DQNConfig(exploration="curious"), 7, GridFrames(env.renderer), 10, "intra")
