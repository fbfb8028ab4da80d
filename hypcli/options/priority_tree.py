"""A drop-in for pfrl's `PrioritizedBuffer` that samples exactly as it does, several times faster.

pfrl's buffer keeps its priority sums and minima in trees of nested lists updated by recursive
functions, which cost about a quarter of the hierarchical agent's step time. `PriorityBuffer`
keeps the same two trees as flat heap-ordered lists (node i has children 2i and 2i+1) updated
by loops. Every experiment result was produced with pfrl's buffer, so the replacement must
give the same samples, probabilities and `np.random` draws for the same seed; it does, because:

* The trees have pfrl's shape. pfrl's tree spans a power-of-two window of queue positions
  that moves left on each `popleft`, doubles (the old tree becoming the left child) when full,
  and drops to its right child when its left half is empty; `_Trees` does the same to its
  window, so every node covers the same positions as pfrl's.
* Every node holds what pfrl's holds: pfrl recomputes each node on the path of every write as
  `sum([left, right])` (`min([...])`), omitting empty children, so a node's value is a fixed
  function of its children. Here an empty node holds int 0 in the sum tree (`0 + x` is what
  pfrl's `sum([x])` computes) and inf in the min tree, so `left + right` and the min give the
  same floats, of the same types: pfrl's DQN passes float32 priorities, and sums of float32
  stay float32 in both.
* Sampling descends by the same comparisons, with the same `np.random` calls in the same order.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence
from typing import Any

import numpy as np

from hypcli.options.pfrl_util import import_pfrl

import_pfrl()
from pfrl.utils.random import sample_n_k  # noqa: E402

INF = float("inf")


class _Trees:
    """A queue of priorities with pfrl's sum and min trees over it.

    The window holds `size` leaves, `size` a power of two; the leaf of queue position i is
    `size + lead + i` in both lists, where `lead` counts the popped positions still in the
    window. Empty nodes hold 0 (sums) and inf (mins).
    """

    def __init__(self) -> None:
        self.length, self.size, self.lead = 0, 1, 0
        self.sums: list[Any] = [0, 0]
        self.mins: list[Any] = [INF, INF]

    def total(self) -> Any:
        return self.sums[1] if self.length else 0.0

    def min(self) -> Any:
        return self.mins[1] if self.length else np.inf

    def leaf(self, ix: int) -> int:
        return self.size + self.lead + ix

    def _relayout(self, size: int, level_slices) -> None:
        """Move each level's slice of both trees into a window of `size` leaves."""
        sums, mins = [0] * (2 * size), [INF] * (2 * size)
        for new, old in level_slices:
            sums[new] = self.sums[old]
            mins[new] = self.mins[old]
        self.sums, self.mins, self.size = sums, mins, size

    def append(self, priority: Any) -> None:
        if self.lead + self.length == self.size:
            # Full: the tree becomes the left child of a root twice as wide.
            depth = self.size.bit_length()
            self._relayout(2 * self.size, [(slice(2 << d, (2 << d) + (1 << d)), slice(1 << d, 2 << d))
                                           for d in range(depth)])
        self.length += 1
        self.write(self.leaf(self.length - 1), priority, priority)

    def popleft(self) -> None:
        self.write(self.leaf(0), 0, INF)
        self.lead += 1
        self.length -= 1
        if self.length == 0:
            self.__init__()
        elif 2 * self.lead == self.size:
            # The left half is empty: its right child becomes the root.
            depth = self.size.bit_length() - 1
            self._relayout(self.size // 2, [(slice(1 << d, 2 << d), slice(3 << d, 4 << d))
                                            for d in range(depth)])
            self.lead = 0

    def write(self, node: int, total: Any, least: Any) -> None:
        """Set a leaf in both trees and recompute its ancestors."""
        self.write_sum(node, total)
        mins = self.mins
        mins[node] = least
        while node > 1:
            # min([left, right]) keeps the left of equal values; stop where nothing changes.
            other = mins[node ^ 1]
            if node & 1:
                least = least if least < other else other
            else:
                least = other if other < least else least
            node >>= 1
            if mins[node] is least:
                break
            mins[node] = least

    def write_sum(self, node: int, total: Any) -> Any:
        """Set a leaf of the sum tree, recompute its ancestors; return the old value. (Float
        addition commutes, so each sum is the running value plus the sibling.)"""
        sums = self.sums
        old, sums[node] = sums[node], total
        while node > 1:
            total = total + sums[node ^ 1]
            node >>= 1
            sums[node] = total
        return old

    def draw(self, n: int) -> tuple[list[int], list[Any]]:
        """pfrl's `prioritized_sample`: n times, draw a point in [0, total), take the position
        whose priority covers it (descending as pfrl's `_find` does) and zero that priority."""
        sums, size, uniform = self.sums, self.size, np.random.uniform
        drawn, taken = [], []
        for _ in range(n):
            pos, node = uniform(0.0, sums[1]), 1
            while node < size:
                node *= 2
                left = sums[node]
                if not pos < left:
                    pos = pos - left
                    node += 1
            ix = node - size - self.lead
            assert self.live(ix)
            drawn.append(ix)
            taken.append(self.write_sum(node, 0.0))
        return drawn, taken

    def live(self, ix: int) -> bool:
        return 0 <= ix < self.length


class _Queue:
    """The buffer's items: a deque's append, popleft, len and iteration, with indexing in O(1)
    (a deque's walks its blocks: about 1 us per sampled item at 1e5 items)."""

    def __init__(self) -> None:
        self.items: list = []
        self.head = 0

    def __len__(self) -> int:
        return len(self.items) - self.head

    def __getitem__(self, i: int) -> Any:
        if not -len(self) <= i < len(self):
            raise IndexError("queue index out of range")
        return self.items[self.head + i if i >= 0 else i]

    def at(self, indices: Sequence[int]) -> list:
        """The items at `indices`, all in range."""
        items, head = self.items, self.head
        return [items[head + i] for i in indices]

    def __iter__(self):
        return itertools.islice(self.items, self.head, None)

    def append(self, item: Any) -> None:
        self.items.append(item)

    def popleft(self) -> Any:
        if not len(self):
            raise IndexError("pop from an empty queue")
        item, self.items[self.head] = self.items[self.head], None
        self.head += 1
        if 2 * self.head > len(self.items):
            del self.items[:self.head]
            self.head = 0
        return item


class PriorityBuffer:
    """pfrl's `PrioritizedBuffer` (same attributes, methods and results) on `_Trees`."""

    def __init__(self, capacity: int | None = None, wait_priority_after_sampling: bool = True,
                 initial_max_priority: float = 1.0) -> None:
        self.capacity = capacity
        self.data = _Queue()
        self.trees = _Trees()
        self.max_priority = initial_max_priority
        self.wait_priority_after_sampling = wait_priority_after_sampling
        self.flag_wait_priority = False

    def __len__(self) -> int:
        return self.trees.length

    def append(self, value: Any, priority: Any = None) -> None:
        if self.capacity is not None and len(self) == self.capacity:
            self.popleft()
        if priority is None:
            priority = self.max_priority
        self.data.append(value)
        self.trees.append(priority)

    def popleft(self) -> Any:
        assert len(self) > 0
        self.trees.popleft()
        return self.data.popleft()

    def _restore(self, indices: Sequence[int], priorities: list) -> None:
        """Sampling zeroes each sampled priority in the sum tree, as pfrl's does; without
        `wait_priority_after_sampling` they are put back after each of its two draws."""
        trees = self.trees
        if not self.wait_priority_after_sampling:
            for ix, pri in zip(indices, priorities):
                trees.write_sum(trees.leaf(ix), pri)

    def _sample_indices_and_probabilities(self, n: int, uniform_ratio: float):
        trees = self.trees
        total_priority = trees.total()
        min_prob = trees.min() / total_priority
        indices: list = []
        priorities: list = []
        if uniform_ratio > 0:
            n_uniform = np.random.binomial(n, uniform_ratio)
            drawn = list(sample_n_k(trees.length, n_uniform))
            taken = [trees.write_sum(trees.leaf(ix), 0.0) for ix in drawn]
            self._restore(drawn, taken)
            indices.extend(drawn)
            priorities.extend(taken)
            n -= n_uniform
            min_prob = uniform_ratio / len(self) + (1 - uniform_ratio) * min_prob
        drawn, taken = trees.draw(n)
        self._restore(drawn, taken)
        indices.extend(drawn)
        priorities.extend(taken)
        probs = [uniform_ratio / len(self) + (1 - uniform_ratio) * pri / total_priority
                 for pri in priorities]
        return indices, probs, min_prob

    def sample(self, n: int, uniform_ratio: float = 0) -> tuple[list, list, Any]:
        """`n` items, their probabilities of being sampled and the least probability of any."""
        assert not self.wait_priority_after_sampling or not self.flag_wait_priority
        indices, probabilities, min_prob = self._sample_indices_and_probabilities(n, uniform_ratio)
        sampled = self.data.at(indices)
        self.sampled_indices = indices
        self.flag_wait_priority = True
        return sampled, probabilities, min_prob

    def set_last_priority(self, priority: Sequence[Any]) -> None:
        assert not self.wait_priority_after_sampling or self.flag_wait_priority
        assert all([p > 0.0 for p in priority])
        assert len(self.sampled_indices) == len(priority)
        trees = self.trees
        for i, p in zip(self.sampled_indices, priority):
            assert trees.live(i)
            trees.write(trees.leaf(i), p, p)
            self.max_priority = max(self.max_priority, p)
        self.flag_wait_priority = False
        self.sampled_indices = []


def fast_memory(replay: Any) -> Any:
    """Give an empty pfrl `PrioritizedReplayBuffer` (or subclass) a `PriorityBuffer` memory."""
    assert len(replay.memory) == 0, "swap the memory of an empty replay only"
    replay.memory = PriorityBuffer(capacity=replay.memory.capacity)
    return replay


def prioritized_replay(capacity: int) -> Any:
    """pfrl's `PrioritizedReplayBuffer` with default settings, on a `PriorityBuffer`."""
    return fast_memory(import_pfrl().replay_buffers.PrioritizedReplayBuffer(capacity=capacity))
