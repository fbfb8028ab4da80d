"""The fast priority buffer against pfrl's: the same samples, probabilities, draws and sums."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

from hypcli.options.checkpoint import load_replay_state, read_archive, replay_state, write_archive
from hypcli.options.pfrl_util import import_pfrl
from hypcli.options.priority_tree import PriorityBuffer, fast_memory

pfrl = import_pfrl()
from pfrl.collections.prioritized import PrioritizedBuffer  # noqa: E402


def _priority(rng: np.random.Generator):
    """Python floats, float32 (what pfrl's DQN passes) and the odd float64, of any magnitude."""
    p = float(rng.lognormal(0.0, 2.0)) + 1e-6
    kind = rng.integers(3)
    return p if kind == 0 else np.float32(p) if kind == 1 else np.float64(p)


def _same(a, b) -> None:
    assert type(a) is type(b) and (a == b or (a != a and b != b)), (a, b)


def _same_trees(old, new) -> None:
    """Every node of both of pfrl's trees holds what the same node of ours holds."""
    trees = new.trees
    if not len(old):
        return
    left, right = old.priority_sums.bounds
    assert (trees.size, trees.lead) == (right - left, -left)

    def walk(sum_node: list, min_node: list, i: int) -> None:
        if not sum_node:
            assert trees.sums[i] == 0 and trees.mins[i] == np.inf and not min_node
            return
        _same(trees.sums[i], sum_node[2])
        _same(trees.mins[i], min_node[2])
        if i < trees.size:
            walk(sum_node[0], min_node[0], 2 * i)
            walk(sum_node[1], min_node[1], 2 * i + 1)

    walk(old.priority_sums.root, old.priority_mins.root, 1)


def _sample_both(old, new, n: int, uniform_ratio: float, seed: int) -> None:
    np.random.seed(seed)
    expected = old.sample(n, uniform_ratio)
    state = np.random.get_state()[1].copy(), np.random.get_state()[2]
    np.random.seed(seed)
    got = new.sample(n, uniform_ratio)
    assert (np.random.get_state()[1] == state[0]).all() and np.random.get_state()[2] == state[1]
    assert [int(i) for i in new.sampled_indices] == [int(i) for i in old.sampled_indices]
    assert got[0] == expected[0]
    for a, b in zip(got[1], expected[1]):
        _same(a, b)
    _same(got[2], expected[2])


def drive(old, new, rng: np.random.Generator, ops: int, uniform_ratio: float = 0.0,
          item_of=lambda i: i) -> dict:
    """Apply one random sequence of appends (half with no priority; of `item_of(count)`), samples
    of 32 with new priorities, runs of poplefts (as the frame replay prunes) and the odd
    emptying to both; return how many of each were made and the tree widths seen."""
    item, made = 0, {"append": 0, "sample": 0, "popleft": 0, "widths": set()}
    for _ in range(ops):
        r = rng.random()
        if r < 0.3 and len(old) >= 32:
            _sample_both(old, new, 32, uniform_ratio, int(rng.integers(2**31)))
            priorities = [_priority(rng) for _ in range(32)]
            old.set_last_priority(priorities)
            new.set_last_priority(priorities)
            _same(new.max_priority, old.max_priority)
            made["sample"] += 1
        elif 0.3 <= r < 0.32 and len(old):
            pops = len(old) if r < 0.3003 else min(len(old), int(rng.integers(1, 9)))
            for _ in range(pops):
                assert new.popleft() == old.popleft()
            made["popleft"] += pops
        else:
            priority = None if rng.random() < 0.5 else _priority(rng)
            old.append(item_of(item), priority)
            new.append(item_of(item), priority)
            item += 1
            made["append"] += 1
        assert len(new) == len(old)
        if len(old):
            assert (new.data[0], new.data[-1]) == (old.data[0], old.data[-1])
        _same(new.trees.total(), old.priority_sums.sum())
        _same(new.trees.min(), old.priority_mins.min())
        made["widths"].add(new.trees.size)
        if rng.random() < 0.02:
            assert list(new.data) == list(old.data)
            _same_trees(old, new)
    return made


@pytest.mark.parametrize("capacity,seed,uniform_ratio", [
    (37, 0, 0.0), (37, 1, 0.0), (1000, 2, 0.0), (None, 3, 0.0), (37, 4, 0.25), (1000, 5, 0.5)])
def test_matches_pfrl(capacity: int | None, seed: int, uniform_ratio: float) -> None:
    old, new = PrioritizedBuffer(capacity=capacity), PriorityBuffer(capacity=capacity)
    made = drive(old, new, np.random.default_rng(seed), 2500, uniform_ratio)
    assert made["sample"] > 500 and made["popleft"] > 50


def test_matches_pfrl_without_waiting_for_priorities() -> None:
    old = PrioritizedBuffer(capacity=37, wait_priority_after_sampling=False)
    new = PriorityBuffer(capacity=37, wait_priority_after_sampling=False)
    rng = np.random.default_rng(6)
    for _ in range(600):
        priority = _priority(rng)
        old.append(0, priority)
        new.append(0, priority)
        if len(old) >= 32:
            _sample_both(old, new, 32, 0.25, int(rng.integers(2**31)))


def test_pickled_buffer_continues_identically() -> None:
    old, new = PrioritizedBuffer(capacity=37), PriorityBuffer(capacity=37)
    rng = np.random.default_rng(7)
    drive(old, new, rng, 500)
    old, new = pickle.loads(pickle.dumps(old)), pickle.loads(pickle.dumps(new))
    drive(old, new, rng, 500)


def test_replay_state_continues_identically(tmp_path) -> None:
    """A replay's plain-data state (transitions, both trees leaf for leaf, the highest
    priority), through an archive into a fresh replay, goes on as pfrl's buffer does."""
    old = PrioritizedBuffer(capacity=37)
    replay = fast_memory(pfrl.replay_buffers.PrioritizedReplayBuffer(capacity=37))
    rng = np.random.default_rng(7)
    as_transition = lambda i: [{"state": i, "is_state_terminal": i % 5 == 0}]  # noqa: E731
    made = drive(old, replay.memory, rng, 500, item_of=as_transition)
    assert made["popleft"] > 0 and len(made["widths"]) > 1
    write_archive(tmp_path / "replay.zip", "replay", replay_state(replay))
    fresh = fast_memory(pfrl.replay_buffers.PrioritizedReplayBuffer(capacity=37))
    load_replay_state(fresh, read_archive(tmp_path / "replay.zip", "replay"))
    _same_trees(old, fresh.memory)
    _same(fresh.memory.max_priority, old.max_priority)
    drive(old, fresh.memory, rng, 500, item_of=as_transition)


def test_fast_memory_swaps_an_empty_replays_memory() -> None:
    replay = fast_memory(pfrl.replay_buffers.PrioritizedReplayBuffer(capacity=10))
    assert isinstance(replay.memory, PriorityBuffer) and replay.memory.capacity == 10
    for t in range(12):
        replay.append(t, 0, 0.0, t + 1)
    assert len(replay) == 10
    assert len(replay.sample(4)) == 4
