"""The frame replay: handles reconstruct the stacks that were seen, eviction, memory, pfrl DQN."""

from __future__ import annotations

import tracemalloc

import numpy as np
import pytest
import torch

from hypcli.options.checkpoint import load_replay_state, read_archive, replay_state, write_archive
from hypcli.options.frame_replay import FrameReplayBuffer, FrameStore
from hypcli.options.pfrl_util import import_pfrl


def _episodes(replay: FrameReplayBuffer, rng: np.random.Generator, lengths: list[int],
              seen: dict[int, np.ndarray]) -> None:
    """Feed episodes of random stacks the way an env wrapper does; remember every stack seen."""
    for length in lengths:
        stack = rng.integers(0, 256, (4, 84, 84), dtype=np.uint8)
        handle = replay.frames.start(stack)
        seen[handle] = stack.copy()
        for t in range(length):
            stack = np.concatenate([stack[1:], rng.integers(0, 256, (1, 84, 84), dtype=np.uint8)])
            nxt = replay.frames.advance(stack)
            seen[nxt] = stack.copy()
            replay.append(handle, int(rng.integers(18)), float(t == length - 1), nxt,
                          is_state_terminal=t == length - 1)
            handle = nxt


def test_round_trip_reconstructs_the_stacks_seen() -> None:
    replay = FrameReplayBuffer(capacity=1000)
    seen: dict[int, np.ndarray] = {}
    _episodes(replay, np.random.default_rng(0), [5, 1, 12, 3], seen)
    assert len(replay) == 21
    batch = replay.sample(21)
    states = replay.batch_states([e[0]["state"] for e in batch], torch.device("cpu"), lambda x: x)
    nexts = replay.batch_states([e[0]["next_state"] for e in batch], torch.device("cpu"), lambda x: x)
    assert states.dtype == torch.uint8 and tuple(states.shape) == (21, 4, 84, 84)
    for e, s, n in zip(batch, states.numpy(), nexts.numpy()):
        np.testing.assert_array_equal(s, seen[e[0]["state"]])
        np.testing.assert_array_equal(n, seen[e[0]["next_state"]])


def test_overwritten_frames_evict_their_transitions() -> None:
    replay = FrameReplayBuffer(capacity=1000, frame_capacity=40)
    seen: dict[int, np.ndarray] = {}
    _episodes(replay, np.random.default_rng(1), [7] * 20, seen)
    replay.sample(1)
    replay.update_errors([0.5])
    assert 0 < len(replay) <= 40 - 4
    batch = replay.sample(len(replay))
    got = replay.batch_states([e[0]["state"] for e in batch], "cpu", lambda x: x).numpy()
    for e, s in zip(batch, got):
        np.testing.assert_array_equal(s, seen[e[0]["state"]])
    with pytest.raises(IndexError, match="outside the stored frames"):
        replay.frames.stacks([3])
    assert not replay.frames.live(3) and replay.frames.live(replay.frames.next_id - 1)


def test_store_needs_room_for_a_stack() -> None:
    with pytest.raises(ValueError):
        FrameStore(3)
    with pytest.raises(ValueError, match="stack"):
        FrameStore(10).start(np.zeros((3, 84, 84), np.uint8))


def _bytes_per_transition(make, n: int) -> float:
    rng = np.random.default_rng(2)
    tracemalloc.start()
    base = tracemalloc.get_traced_memory()[0]
    replay = make()
    for _ in range(n // 50):
        obs = rng.integers(0, 256, (4, 84, 84), dtype=np.uint8)
        prev = replay.frames.start(obs) if hasattr(replay, "frames") else obs
        for t in range(50):
            obs = np.concatenate([obs[1:], rng.integers(0, 256, (1, 84, 84), dtype=np.uint8)])
            nxt = replay.frames.advance(obs) if hasattr(replay, "frames") else obs
            replay.append(prev, 0, 0.0, nxt, is_state_terminal=t == 49)
            prev = nxt
    used = tracemalloc.get_traced_memory()[0] - base
    tracemalloc.stop()
    assert len(replay) == n
    return used / n


def test_memory_per_transition_against_stock_replay() -> None:
    pfrl = import_pfrl()
    n = 400
    lean = _bytes_per_transition(lambda: FrameReplayBuffer(capacity=n, frame_capacity=n + n // 4 + 4), n)
    stock = _bytes_per_transition(lambda: pfrl.replay_buffers.PrioritizedReplayBuffer(capacity=n), n)
    # the stock buffer keeps one 28 KB stack per transition (next_state is the next state's
    # array); the lean one a 7 KB frame, plus the ring's 25% headroom
    assert stock > 28_000 and lean < 10_000 and stock / lean > 3, (lean, stock)


class _Pixels(torch.nn.Module):
    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.float() / 255


def test_pfrl_dqn_trains_on_handles(tmp_path) -> None:
    pfrl = import_pfrl()
    torch.manual_seed(0)
    model = torch.nn.Sequential(_Pixels(), torch.nn.Flatten(), torch.nn.Linear(4 * 84 * 84, 3),
                                pfrl.q_functions.DiscreteActionValueHead())
    replay = FrameReplayBuffer(capacity=200)
    agent = pfrl.agents.DQN(model, torch.optim.Adam(model.parameters(), 1e-3), replay, 0.9,
                            pfrl.explorers.ConstantEpsilonGreedy(0.5, lambda: 0),
                            replay_start_size=16, minibatch_size=8, update_interval=1,
                            target_update_interval=4, batch_states=replay.batch_states)
    rng = np.random.default_rng(3)
    stack = rng.integers(0, 256, (4, 84, 84), dtype=np.uint8)
    handle = replay.frames.start(stack)
    for t in range(60):
        agent.act(handle)
        stack = np.concatenate([stack[1:], rng.integers(0, 256, (1, 84, 84), dtype=np.uint8)])
        handle = replay.frames.advance(stack)
        agent.observe(handle, 1.0, False, t == 59)
    assert agent.optim_t > 0 and len(replay) == 60
    write_archive(tmp_path / "replay.zip", "replay", replay_state(replay))
    other = FrameReplayBuffer(capacity=200)
    load_replay_state(other, read_archive(tmp_path / "replay.zip", "replay"))
    assert len(other) == 60 and other.frames.next_id == replay.frames.next_id
    np.testing.assert_array_equal(other.frames.stacks([handle]), replay.frames.stacks([handle]))
    np.random.seed(5)
    want = replay.sample(8)
    np.random.seed(5)
    got = other.sample(8)  # the same transitions, probabilities and weights (beta came back)
    assert [e[0]["state"] for e in got] == [e[0]["state"] for e in want]
    assert [e[0]["weight"] for e in got] == [e[0]["weight"] for e in want]
