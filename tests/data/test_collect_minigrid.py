"""`hyp collect minigrid`: coverage, labels, determinism and interruption."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hypcli.data.collect_minigrid import (MiniGridCollectConfig, collect_minigrid, states_from_dataset,
                                          systematic_states)
from hypcli.data.schema import open_dataset
from hypcli.envs import make_layout
from hypcli.envs.predicates import MINIGRID_SUBGOALS, predicate_table


def test_systematic_coverage() -> None:
    layout = make_layout(0)
    states = systematic_states(layout)
    left = len(layout.left_cells())
    right = len(layout.right_cells())
    # no key: left cells minus 3 keys; carrying one key: minus 2; door open: plus doorway and right room
    expected = 4 * ((left - 3) + 3 * (left - 2) + (left - 2 + 1 + right))
    assert len(states) == expected
    assert set(states[:, 2]) == {0, 1, 2, 3}
    assert len({tuple(s) for s in states}) == len(states), "no state twice"


def test_labels_follow_state(minigrid_labeled: Path) -> None:
    ds = open_dataset(minigrid_labeled)
    states = states_from_dataset(ds.state)
    table = predicate_table(states, make_layout(0))
    for name in MINIGRID_SUBGOALS:
        assert np.array_equal(ds.labels[name], table[name].astype(np.int8))
        assert (ds.labels[name] == 1).any() and (ds.labels[name] == 0).any()


def test_unlabeled_keeps_true_labels(minigrid_unlabeled: Path) -> None:
    ds = open_dataset(minigrid_unlabeled)
    assert ds.role == "unlabeled" and ds.dataset_id == "hypcli/doormultikey/unlabeled-v0"
    assert set(np.unique(ds.state["task_seed"])) == {1, 2}
    assert (ds.labels["CollectRedKey"] >= 0).all()


def test_frames_render_the_stored_state(minigrid_labeled: Path) -> None:
    import gymnasium as gym
    from hypcli.envs import DOORMULTIKEY_ID

    ds = open_dataset(minigrid_labeled)
    env = gym.make(DOORMULTIKEY_ID, task_seed=0).unwrapped
    env.reset()
    for i in range(0, len(ds), 37):
        env.set_state(states_from_dataset(ds.state)[i])
        expected = np.pad(env.get_frame(highlight=False, tile_size=10).transpose(2, 0, 1),
                          ((0, 0), (2, 2), (2, 2)))
        assert np.array_equal(ds.observations[i], expected)


def test_deterministic(tmp_path: Path) -> None:
    paths = [collect_minigrid(MiniGridCollectConfig(seeds=[3], out=tmp_path / f"{i}.h5",
                                                    random_placements=50), show_progress=False)
             for i in range(2)]
    a, b = (open_dataset(p) for p in paths)
    assert np.array_equal(a.observations, b.observations)
    assert all(np.array_equal(a.state[k], b.state[k]) for k in a.state)
    c = open_dataset(collect_minigrid(MiniGridCollectConfig(seeds=[3], out=tmp_path / "c.h5",
                                                            random_placements=50, rng_seed=1),
                                      show_progress=False))
    assert not np.array_equal(a.state["agent_pos"], c.state["agent_pos"])
