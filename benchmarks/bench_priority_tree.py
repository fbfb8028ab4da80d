"""Prioritized buffer speed: pfrl's `PrioritizedBuffer` against hypcli's `PriorityBuffer`.

A DQN's use of its replay: buffers filled to CAPACITY, then ROUNDS rounds of one append, one
sample of 32 and 32 new priorities, made by pfrl's `priority_from_errors` from float32 TD
errors (what pfrl's DQN passes) and from Python floats (the intra-option learner's). Both buffers see the same draws and return the
same samples (checked here too). Times are CPU seconds of this process, the two buffers
interleaved in blocks so that a change in machine load hits both.
Run: .venv/bin/python benchmarks/bench_priority_tree.py [rounds]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from common import machine_line  # noqa: E402

from hypcli.options.pfrl_util import import_pfrl  # noqa: E402
from hypcli.options.priority_tree import PriorityBuffer  # noqa: E402

pfrl = import_pfrl()
from pfrl.collections.prioritized import PrioritizedBuffer  # noqa: E402

CAPACITY, BATCH, BLOCK = 100_000, 32, 1000


def rounds(buffer, n: int, priorities: np.ndarray, seed: int) -> tuple[float, list]:
    np.random.seed(seed)
    sampled = []
    cpu = time.process_time()
    for k in range(n):
        buffer.append(k)
        items, _, _ = buffer.sample(BATCH)
        buffer.set_last_priority(priorities[k])
        sampled.append(items[0])
    return time.process_time() - cpu, sampled


def main(n_rounds: int = 20_000) -> None:
    print(machine_line())
    rng = np.random.default_rng(0)
    for kind in ("float32", "float"):
        errors = np.abs(rng.normal(0.0, 0.5, (n_rounds, BATCH))).astype(np.float32)
        weighting = pfrl.replay_buffers.PrioritizedReplayBuffer(capacity=1)
        priorities = [weighting.priority_from_errors(e if kind == "float32" else e.tolist()) for e in errors]
        buffers = {"pfrl": PrioritizedBuffer(capacity=CAPACITY), "hypcli": PriorityBuffer(capacity=CAPACITY)}
        cpu = {name: 0.0 for name in buffers}
        for name, buffer in buffers.items():
            start = time.process_time()
            for k in range(CAPACITY):
                buffer.append(-k, None if k % 2 else priorities[k % n_rounds][0])
            cpu[name + " fill"] = time.process_time() - start
        for block in range(0, n_rounds, BLOCK):
            got = {}
            for name, buffer in buffers.items():
                seconds, got[name] = rounds(buffer, min(BLOCK, n_rounds - block),
                                            priorities[block:block + BLOCK], block)
                cpu[name] += seconds
            assert got["pfrl"] == got["hypcli"]
        print(f"{kind} priorities, {n_rounds} rounds of append + sample({BATCH}) + set_last_priority "
              f"at {CAPACITY}: pfrl {cpu['pfrl']:.1f} cpu-s, hypcli {cpu['hypcli']:.1f} cpu-s "
              f"({cpu['pfrl'] / cpu['hypcli']:.1f}x); filling: pfrl {cpu['pfrl fill']:.1f}, "
              f"hypcli {cpu['hypcli fill']:.1f} cpu-s")


if __name__ == "__main__":
    main(*map(int, sys.argv[1:]))
