"""The tile-id torso: the same function and gradients as the frame torso on DoorMultiKey states."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.layout import DOOR_CLOSED, DOOR_LOCKED, DOOR_OPEN
from hypcli.errors import HypError
from hypcli.options import DQNConfig
from hypcli.options.dqn import make_dqn
from hypcli.options.frames import GridFrames, StackFrames
from hypcli.options.learning import IntraOptionDQN
from hypcli.options.networks import GridTorso, TileTorso, grid_of


def varied_states(env: DoorMultiKeyEnv, n: int = 64) -> np.ndarray:
    """States of a random walk, then edited so that every tile shows up: each door state, keys
    on the floor or carried, the agent on the goal and in the open door, every direction."""
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    states = []
    for _ in range(n):
        env.step(int(rng.integers(7)))
        states.append(env.get_state().copy())
    states = np.stack(states)
    layout = env.layout
    states[:, 4] = np.array([DOOR_OPEN, DOOR_CLOSED, DOOR_LOCKED])[np.arange(n) % 3]
    states[::4, 5:7] = -1  # red key carried
    states[:, 2] = np.arange(n) % 4
    states[0:4, :2], states[0:4, 4] = layout.door, DOOR_OPEN
    states[4:8, :2] = layout.goal
    return states


def test_tile_grids_draw_the_rendered_frames() -> None:
    """Cell (y, x) of a rendered frame is exactly the tile its id names."""
    env = DoorMultiKeyEnv(task_seed=3)
    states = varied_states(env)
    r = env.renderer
    ids = r.tile_ids(states)
    assert len(np.unique(ids)) == len(r.tiles)  # every tile is exercised
    tile, pad, cells = grid_of(r)
    crop = r.render(states)[:, :, pad:pad + cells * tile, pad:pad + cells * tile]
    drawn = r.tiles[ids].transpose(0, 3, 1, 4, 2, 5).reshape(crop.shape)  # (N, y, x, C, ty, tx) -> NCHW
    np.testing.assert_array_equal(drawn, crop)


def test_tile_torso_equals_the_frame_torso_in_value_and_gradient() -> None:
    """On the same weights, TileTorso on tile ids and GridTorso on the frames agree to 1e-5,
    and so do the gradients of a loss through them, the conv weight's included."""
    env = DoorMultiKeyEnv(task_seed=3)
    states = varied_states(env)
    r = env.renderer
    torch.manual_seed(0)
    frames_torso = GridTorso(grid=grid_of(r))
    tiles_torso = TileTorso(r.tiles, grid=grid_of(r))
    tiles_torso.load_state_dict(frames_torso.state_dict())
    by_frames = frames_torso(torch.from_numpy(r.render(states)))
    by_tiles = tiles_torso(torch.from_numpy(r.tile_ids(states)))
    torch.testing.assert_close(by_tiles, by_frames, rtol=1e-5, atol=1e-5)
    weights = torch.randn_like(by_frames)
    (by_frames * weights).sum().backward()
    (by_tiles * weights).sum().backward()
    for (name, a), b in zip(frames_torso.named_parameters(), tiles_torso.parameters()):
        assert a.grad.abs().max() > 0, name
        torch.testing.assert_close(b.grad, a.grad, rtol=1e-5, atol=1e-5, msg=name)


def test_tile_torso_rejects_tiles_that_do_not_fit_its_kernel() -> None:
    with pytest.raises(ValueError, match="do not fit"):
        TileTorso(np.zeros((4, 3, 8, 8), dtype=np.uint8))


def test_the_intra_learner_on_tiles_has_the_frame_learners_q_values() -> None:
    env = DoorMultiKeyEnv(task_seed=3)
    states = varied_states(env, 16)
    torch.manual_seed(0)
    by_frames = IntraOptionDQN(DQNConfig(), 15, 7, env.renderer)
    by_tiles = IntraOptionDQN(DQNConfig(torso="tiles"), 15, 7, env.renderer)
    by_tiles.model.load_state_dict(by_frames.model.state_dict())
    with torch.no_grad():
        torch.testing.assert_close(by_tiles.model(by_tiles._frames(states)),
                                   by_frames.model(by_frames._frames(states)), rtol=1e-5, atol=1e-5)


def test_an_unknown_torso_is_refused() -> None:
    with pytest.raises(HypError, match="unknown torso 'pixels'"):
        DQNConfig(torso="pixels")


def test_pfrls_dqn_on_tiles_has_the_frame_dqns_q_values() -> None:
    """flat-dqn and separately learned options read tile ids through the same pfrl DQN: its
    network and its `batch_states` both follow the torso."""
    env = DoorMultiKeyEnv(task_seed=3)
    states = list(varied_states(env, 16))
    torch.manual_seed(0)
    by_frames = make_dqn(DQNConfig(), 7, GridFrames(env.renderer))
    by_tiles = make_dqn(DQNConfig(torso="tiles"), 7, GridFrames(env.renderer))
    by_tiles.model.load_state_dict(by_frames.model.state_dict())
    tile_batch = by_tiles.batch_states(states, "cpu", by_tiles.phi)
    assert tile_batch.shape == (16, *env.renderer.base_ids.shape)
    with torch.no_grad():
        torch.testing.assert_close(by_tiles.model(tile_batch).q_values,
                                   by_frames.model(by_frames.batch_states(states, "cpu", by_frames.phi)).q_values,
                                   rtol=1e-5, atol=1e-5)


def test_montezumas_options_refuse_the_tile_torso_rather_than_ignore_it() -> None:
    with pytest.raises(HypError, match="Montezuma's options read frame stacks"):
        make_dqn(DQNConfig(torso="tiles"), 18, StackFrames(100, "small"))


def test_remembered_tables_follow_every_change_of_the_weights() -> None:
    """Without autograd a TileTorso reuses its tables until its weights change (a fused Adam
    step, a `load_state_dict`): its outputs stay bitwise those of rebuilding them every call."""
    env = DoorMultiKeyEnv(task_seed=3)
    ids = torch.from_numpy(env.renderer.tile_ids(varied_states(env)))
    torch.manual_seed(0)
    torso = TileTorso(env.renderer.tiles, grid=grid_of(env.renderer))
    target = TileTorso(env.renderer.tiles, grid=grid_of(env.renderer)).requires_grad_(False)
    optimizer = torch.optim.Adam(torso.parameters(), lr=1e-2, fused=True)

    def rebuilt(module: TileTorso) -> torch.Tensor:
        copy = TileTorso(env.renderer.tiles, grid=grid_of(env.renderer))
        copy.load_state_dict(module.state_dict())
        with torch.no_grad():
            return copy(ids)

    assert target.tables_now() is target.tables_now()
    for _ in range(3):
        with torch.no_grad():
            assert torso.tables_now() is torso.tables_now()
        optimizer.zero_grad()
        torso(ids).square().sum().backward()
        optimizer.step()
        with torch.no_grad():
            assert torch.equal(torso(ids), rebuilt(torso))
            before = target(ids)
            target.load_state_dict(torso.state_dict())
            assert not torch.equal(target(ids), before)
            assert torch.equal(target(ids), rebuilt(torso))


def test_neighbours_name_each_cells_3x3_neighbours() -> None:
    """The id of the neighbour at offset k = 3 dy + dx, T off the grid, cell by cell."""
    env = DoorMultiKeyEnv(task_seed=3)
    ids = env.renderer.tile_ids(varied_states(env, 4))
    torso = TileTorso(env.renderer.tiles, grid=grid_of(env.renderer))
    n_tiles, (n, cells, _) = torso.n_tiles, ids.shape
    near = torso.neighbours(torch.from_numpy(ids)).view(n, cells, cells, 9).numpy()
    for i in range(n):
        for y in range(cells):
            for x in range(cells):
                for k in range(9):
                    ny, nx = y + k // 3 - 1, x + k % 3 - 1
                    inside = 0 <= ny < cells and 0 <= nx < cells
                    assert near[i, y, x, k] == (ids[i, ny, nx] if inside else n_tiles)


def test_a_single_state_skips_the_distinct_neighbourhoods_and_keeps_its_features() -> None:
    """One state (a greedy action) takes the path without `torch.unique`: its features are
    those the same state gets inside a batch (up to the linear layer's rounding, which differs
    between one row and many)."""
    env = DoorMultiKeyEnv(task_seed=3)
    ids = torch.from_numpy(env.renderer.tile_ids(varied_states(env, 8)))
    torch.manual_seed(0)
    torso = TileTorso(env.renderer.tiles, grid=grid_of(env.renderer))
    with torch.no_grad():
        batch = torso(ids)
        for i in range(len(ids)):
            torch.testing.assert_close(torso(ids[i:i + 1])[0], batch[i], rtol=1e-6, atol=1e-6)
