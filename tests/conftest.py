"""Shared fixtures: tiny DoorMultiKey datasets and Montezuma ladder frames, made once per session.
Under pytest-xdist, the test files are ordered so that each worker's share starts with its
long files (see `pytest_collection_modifyitems`)."""

from __future__ import annotations

import os
from itertools import groupby
from pathlib import Path

import numpy as np
import pytest
import torch

torch.set_num_threads(1)

SLOW_FILES = {
    "agent/test_agent.py": 150, "experiments/test_montezuma_classifier.py": 40,
    "options/test_option.py": 40, "experiments/test_sweep.py": 40,
    "experiments/test_montezuma_policy.py": 33, "options/test_intra.py": 28,
    "classifiers/test_classifier_train.py": 24, "agent/test_checkpoint.py": 23,
    "test_docs.py": 20, "agent/test_selection_agent.py": 19, "test_probe.py": 16,
    "test_cli.py": 15, "options/test_priority_tree.py": 13, "experiments/test_report.py": 8,
}
"""Process CPU seconds of the longest test files on a 2-core AMD EPYC at 1 torch thread
(`--durations` and per-test process times), for the order below; a file left out counts as
short. Stale numbers only make the order less good, never a test wrong."""


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    """Order the files for `--dist worksteal`, which hands worker i the i-th of equal slices of
    the collection and lets an idle worker steal the end of another's slice: each slice gets
    long files, longest first (each to the slice with the least long work so far), then short
    files to fill it, so that every worker starts long and ends on short, stealable tests. A
    file's own tests keep their order; without xdist nothing moves."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    if workers < 2 or not items:
        return
    root = Path(__file__).parent
    files = [list(group) for _, group in groupby(items, key=lambda item: item.path)]

    def weight(group: list[pytest.Item]) -> float:
        name = group[0].path.relative_to(root).as_posix() if group[0].path.is_relative_to(root) else ""
        return SLOW_FILES.get(name, 0.0)

    slow = sorted((g for g in files if weight(g)), key=weight, reverse=True)
    short = [g for g in files if not weight(g)]
    quota = [len(items) // workers + (1 if i >= workers - len(items) % workers else 0)
             for i in range(workers)]  # the slice sizes worksteal hands out
    slices: list[list[pytest.Item]] = [[] for _ in range(workers)]
    work = [0.0] * workers
    for group in slow:
        i = min(range(workers), key=lambda j: (work[j], len(slices[j])))
        slices[i] += group
        work[i] += weight(group)
    rest = [item for group in short for item in group]
    for i in range(workers):
        take = max(0, quota[i] - len(slices[i]))
        slices[i] += rest[:take]
        rest = rest[take:]
    items[:] = [item for part in slices for item in part] + rest


@pytest.fixture(scope="session")
def minigrid_labeled(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from hypcli.data.collect_minigrid import MiniGridCollectConfig, collect_minigrid

    out = tmp_path_factory.mktemp("data") / "labeled.h5"
    return collect_minigrid(MiniGridCollectConfig(seeds=[0], out=out, random_placements=100),
                            show_progress=False)


@pytest.fixture(scope="session")
def minigrid_unlabeled(tmp_path_factory: pytest.TempPathFactory) -> Path:
    from hypcli.data.collect_minigrid import MiniGridCollectConfig, collect_minigrid

    out = tmp_path_factory.mktemp("data") / "unlabeled.h5"
    return collect_minigrid(MiniGridCollectConfig(seeds=[1, 2], out=out, unlabeled=True,
                                                  random_placements=100), show_progress=False)


@pytest.fixture(scope="session")
def ladder_climb() -> tuple[np.ndarray, np.ndarray]:
    """(frames, ClimbDownLadder labels) of a climb down room 1's left ladder and a few steps
    standing at its base: (N, 4, 84, 84) uint8 stacks and (N, 1) int8 labels."""
    from hypcli.envs.ladders import at_base
    from hypcli.envs.montezuma import MontezumaSim, climb_down

    sim = MontezumaSim()
    frames, labels = [], []

    def record(s: MontezumaSim, p) -> None:
        if s.stack_valid:
            frames.append(s.observation())
            labels.append(at_base(p.room, p.x, p.y, p.standing))

    climb_down(sim, 1, (21, 192), on_step=record)
    for _ in range(6):  # stand at the base a little longer
        sim.step(0)
        record(sim, sim.player())
    sim.close()
    return np.stack(frames), np.array(labels, dtype=np.int8)[:, None]
