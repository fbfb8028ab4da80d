"""The Montezuma env wrapper, the direct ALE driver and the room loader."""

from __future__ import annotations

import numpy as np
import pytest

from hypcli.envs.ladders import LADDER_BASES, X_WINDOW, at_base
from hypcli.envs.montezuma import (NOOP, NUM_ROOMS, RAM_ROW, STACK, UP, MontezumaSim, check_room,
                                   ladder_probe, make_montezuma_env, pyramid_row, ram_to_pixel,
                                   room_background)
from hypcli.errors import HypError


@pytest.fixture(scope="module")
def sim() -> MontezumaSim:
    """One sim for the module: its room anchors are cached after the first load."""
    s = MontezumaSim()
    yield s
    s.close()


def _actions(n: int, seed: int = 0) -> list[int]:
    return [int(a) for a in np.random.default_rng(seed).integers(0, 18, size=n)]


def test_env_shapes() -> None:
    env = make_montezuma_env()
    obs, _ = env.reset(seed=0)
    assert env.action_space.n == 18
    assert env.observation_space.shape == (STACK, 84, 84)
    obs = np.asarray(obs)
    assert obs.shape == (STACK, 84, 84) and obs.dtype == np.uint8
    obs, reward, terminated, truncated, _ = env.step(0)
    assert np.asarray(obs).shape == (STACK, 84, 84) and not terminated and not truncated
    env.close()


def test_deterministic() -> None:
    runs = []
    for _ in range(2):
        env = make_montezuma_env()
        obs, _ = env.reset(seed=3)
        frames = [np.asarray(obs)]
        for a in _actions(60):
            frames.append(np.asarray(env.step(a)[0]))
        runs.append(np.stack(frames))
        env.close()
    assert np.array_equal(runs[0], runs[1])
    assert len({f.tobytes() for f in runs[0]}) > 5  # the player moved: frames change


def test_sim_matches_wrappers() -> None:
    """Stepped alike from a reset, the sim's stacks equal AtariPreprocessing + FrameStack's."""
    env = make_montezuma_env()
    obs, _ = env.reset(seed=0)
    sim = MontezumaSim()
    assert np.array_equal(np.asarray(obs), sim.reset())
    for a in _actions(120, seed=1):
        obs = env.step(a)[0]
        sim.step(a)
        assert np.array_equal(np.asarray(obs), sim.observation())
    env.close()
    sim.close()


def test_restore_rebuilds_the_stack(sim: MontezumaSim) -> None:
    """After a jump the stack is invalid (the ALE keeps no screen); STACK steps rebuild it exactly."""
    sim.reset()
    for a in (3, 3, 5, 5, 5):
        sim.step(a)
    mid = sim.clone()
    actions = (5, 5, 0, 4)
    for a in actions:
        sim.step(a)
    replayed = sim.observation()
    for _ in range(5):
        sim.step(2)
    sim.restore(mid)
    assert not sim.stack_valid and not sim.observation().any()
    for a in actions:
        sim.step(a)
    assert sim.stack_valid
    assert np.array_equal(sim.observation(), replayed)


def test_room_loader_loads_every_room(sim: MontezumaSim) -> None:
    frames = {}
    for room in range(NUM_ROOMS):
        sim.load_room(room)
        p = sim.player()
        assert p.room == room and p.standing and p.lives == 5
        assert sim.ale.getRAM()[RAM_ROW] == pyramid_row(room)
        sim.step(NOOP)  # a fresh screen
        frames[room] = sim.ale.getScreenRGB()[47:].tobytes()  # below the score line
    # each room shows its own walls and objects; only the dark rooms 19/23 and 20/22 look
    # alike where the player enters them
    assert all(frames[r] != frames[1] for r in range(NUM_ROOMS) if r != 1)
    assert len(set(frames.values())) == NUM_ROOMS - 2


# Idle steps before placing, so that the spiders of rooms 4, 13 and 21 have walked away
# from the ladder.
SAFE_WAIT = {4: 40, 13: 40, 21: 40}


@pytest.mark.parametrize("room", sorted(LADDER_BASES))
def test_each_ladder_room_shows_its_ladder(sim: MontezumaSim, room: int) -> None:
    """At each listed base pressing UP mounts a ladder; just outside the window it does not."""
    for bx, by in LADDER_BASES[room]:
        # outside offsets leave room for the room-1 conveyor, which drifts the player left
        for dx, expect in ((0, True), (X_WINDOW[0] - 4, False), (X_WINDOW[1] + 6, False)):
            sim.load_room(room)
            for _ in range(SAFE_WAIT.get(room, 0)):
                sim.step(NOOP)
            p = sim.place(bx + dx, by, settle=1)
            assert p.standing, (room, dx, p)
            assert ladder_probe(sim) is expect, (room, dx, p)
            assert at_base(p.room, p.x, p.y, p.standing) is expect


def test_probe_does_not_move_the_player(sim: MontezumaSim) -> None:
    sim.load_room(6)
    before = sim.place(77, 235, settle=1)
    assert ladder_probe(sim)
    assert sim.player() == before
    sim.step(UP)
    assert sim.player().on_ladder


def test_room_background_has_no_player(sim: MontezumaSim) -> None:
    bg = room_background(1, sim)
    assert bg.shape == (210, 160, 3) and bg.dtype == np.uint8
    sim.load_room(1)
    sim.place(21, 148, settle=1)
    frame = sim.ale.getScreenRGB()
    diff = np.argwhere(np.abs(frame.astype(int) - bg.astype(int)).sum(axis=2)[47:] > 0)
    diff[:, 0] += 47
    col, row = ram_to_pixel(21, 148)
    assert len(diff)  # the player is drawn in the frame but not in the background
    assert np.all(np.abs(diff[:, 1] - col) <= 8)
    assert np.all((diff[:, 0] <= row) & (diff[:, 0] >= row - 24))


def test_unknown_room() -> None:
    with pytest.raises(HypError, match="unknown room 24"):
        check_room(24)
    with pytest.raises(HypError, match="unknown room -1"):
        pyramid_row(-1)
