"""Shared fixtures: tiny DoorMultiKey datasets, made once per session."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

torch.set_num_threads(1)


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
