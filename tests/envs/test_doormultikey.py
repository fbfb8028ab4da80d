"""DoorMultiKey: layouts, dynamics, and frames identical to minigrid's own render."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from minigrid.core.actions import Actions

from hypcli.envs import DOORMULTIKEY_ID, DoorMultiKeyEnv, make_layout
from hypcli.envs.layout import DOOR_LOCKED, DOOR_OPEN, KEY_COLORS


def minigrid_frame(env: DoorMultiKeyEnv) -> np.ndarray:
    """What minigrid itself draws (full view, no highlight), padded to 84 and made CHW."""
    img = env.get_frame(highlight=False, tile_size=10).transpose(2, 0, 1)
    return np.pad(img, ((0, 0), (2, 2), (2, 2)))


def test_check_env() -> None:
    check_env(gym.make(DOORMULTIKEY_ID).unwrapped, skip_render_check=True)


def test_observation_space() -> None:
    env = gym.make(DOORMULTIKEY_ID, task_seed=4)
    obs, _ = env.reset()
    assert obs.shape == (3, 84, 84) and obs.dtype == np.uint8
    assert env.observation_space.contains(obs)


def test_seed_fixes_layout() -> None:
    env = gym.make(DOORMULTIKEY_ID)
    first, _ = env.reset(seed=5)
    for _ in range(10):
        env.step(env.action_space.sample())
    again, _ = env.reset()
    assert np.array_equal(first, again), "a reset without a seed keeps the task"
    other, _ = env.reset(seed=6)
    assert not np.array_equal(first, other)
    fixed = gym.make(DOORMULTIKEY_ID, task_seed=5)
    assert np.array_equal(fixed.reset(seed=123)[0], first), "task_seed wins over the reset seed"


@pytest.mark.parametrize("seed", range(40))
def test_layout_rules(seed: int) -> None:
    layout = make_layout(seed)
    left = set(layout.left_cells())
    assert 3 <= layout.wall_x <= 5 and 1 <= layout.door_y <= 6
    assert layout.goal == (6, 6)
    assert all(k in left for k in layout.key_starts)
    assert (layout.wall_x - 1, layout.door_y) not in layout.key_starts, "no key in front of the door"
    assert layout.agent_start[:2] in left and layout.agent_start[:2] not in layout.key_starts
    assert len(set(layout.key_starts)) == 3


def test_frames_match_minigrid_render() -> None:
    env = gym.make(DOORMULTIKEY_ID).unwrapped
    rng = np.random.default_rng(0)
    for seed in range(4):
        obs, _ = env.reset(seed=seed)
        assert np.array_equal(obs, minigrid_frame(env))
        for _ in range(300):
            obs, _, terminated, truncated, _ = env.step(int(rng.integers(6)))
            assert np.array_equal(obs, minigrid_frame(env))
            if terminated or truncated:
                env.reset()


def test_one_state_renders_as_in_a_batch() -> None:
    """The one-state path of `render` and `tile_ids` (Python ints, no numpy gathers) paints
    what the batch path does, on the goal, in the open door and with keys carried."""
    env = DoorMultiKeyEnv(task_seed=3, random_start=True)
    layout, renderer = env.layout, env.renderer
    rng = np.random.default_rng(1)
    states = []
    for _ in range(6):
        env.reset()
        for _ in range(150):
            env.step(int(rng.integers(6)))
            states.append(env.get_state())
    for cell in (layout.goal, layout.door):
        state = layout.start_state()
        state[:5] = (*cell, 2, -1, DOOR_OPEN)
        states.append(state)
    states = np.stack(states)
    assert (states[:, 3] >= 0).any() and (states[:, 4] == DOOR_OPEN).any()
    frames, ids = renderer.render(states), renderer.tile_ids(states)
    for i, state in enumerate(states):
        assert np.array_equal(renderer.render(state[None])[0], frames[i])
        assert np.array_equal(renderer.tile_ids(state)[0], ids[i])
    inside_closed = layout.start_state()
    inside_closed[:2] = layout.door
    for one_or_two in (inside_closed[None], np.stack([inside_closed] * 2)):
        with pytest.raises(ValueError, match="inside a closed door"):
            renderer.render(one_or_two)


def test_state_round_trip() -> None:
    env = gym.make(DOORMULTIKEY_ID, task_seed=2).unwrapped
    env.reset()
    state = env.layout.start_state()
    assert np.array_equal(env.get_state(), state)
    carrying_green = state.copy()
    carrying_green[3] = KEY_COLORS.index("green")
    carrying_green[7:9] = -1
    env.set_state(carrying_green)
    assert np.array_equal(env.get_state(), carrying_green)
    assert env.carrying is env.keys[1]
    assert np.array_equal(env.gen_obs(), minigrid_frame(env))


def _face_door(env: DoorMultiKeyEnv, carrying: int) -> None:
    """Stand in front of the door facing it, carrying key `carrying`."""
    layout = env.layout
    state = layout.start_state()
    state[:3] = (layout.wall_x - 1, layout.door_y, 0)
    state[3] = carrying
    state[5 + 2 * carrying:7 + 2 * carrying] = -1
    env.set_state(state)


@pytest.mark.parametrize("color", ["green", "blue"])
def test_only_red_opens_the_door(color: str) -> None:
    env = gym.make(DOORMULTIKEY_ID, task_seed=0).unwrapped
    env.reset()
    _face_door(env, KEY_COLORS.index(color))
    env.step(Actions.toggle)
    assert env.get_state()[4] == DOOR_LOCKED
    _face_door(env, KEY_COLORS.index("red"))
    env.step(Actions.toggle)
    assert env.get_state()[4] == DOOR_OPEN


def test_goal_rewards_and_terminates() -> None:
    env = gym.make(DOORMULTIKEY_ID, task_seed=0).unwrapped
    env.reset()
    state = env.layout.start_state()
    state[:5] = (6, 5, 1, -1, DOOR_OPEN)
    env.set_state(state)
    _, reward, terminated, _, _ = env.step(Actions.forward)
    assert terminated and reward > 0


def test_import_hypcli_registers_the_env() -> None:
    """A fresh interpreter: `import hypcli` alone makes gym.make find the env."""
    import subprocess
    import sys

    code = ("import gymnasium as gym, hypcli; env = gym.make('hypcli/DoorMultiKey-v0', task_seed=3); "
            "obs, _ = env.reset(); print(type(env.unwrapped).__name__, getattr(obs, 'shape', None))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("DoorMultiKeyEnv")
