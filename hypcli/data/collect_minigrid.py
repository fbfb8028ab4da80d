"""`hyp collect minigrid`: labeled and unlabeled DoorMultiKey datasets.

States are built directly as compact state vectors, labelled by the ground-truth predicates
and rendered in batches, so collection never steps the env.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Annotated

import numpy as np

from hypcli.data.schema import write_dataset
from hypcli import DOORMULTIKEY_ID
from hypcli.envs.layout import DOOR_LOCKED, DOOR_OPEN, KEY_COLORS, STATE_SIZE, Layout, make_layout
from hypcli.envs.predicates import MINIGRID_SUBGOALS, predicate_table
from hypcli.progress import progress_bar
from hypcli.validation import Count, Natural, Range, Seed, check

RENDER_BATCH = 512


@dataclass
class MiniGridCollectConfig:
    """Options of one `hyp collect minigrid` run."""

    seeds: list[Seed] = field(default_factory=lambda: [0])
    """Task seeds (layouts): '0', '1,2' or '3-9'."""
    out: Path = Path("datasets/doormultikey-labeled.h5")
    """Output HDF5 file."""
    unlabeled: bool = False
    """Mark the file as unlabeled: its true labels are kept for evaluation only."""
    random_placements: Natural = 500
    """Random agent/key/door placements per seed, beyond the systematic states."""
    rng_seed: Seed = 0
    """Seed of the random placements."""
    size: Annotated[int, Range(6)] = 8
    """Side of the DoorMultiKey grid."""
    tile_size: Count = 10
    """Pixels per grid cell of the rendered frames."""
    force: bool = False
    """Overwrite an existing output file."""

    def __post_init__(self) -> None:
        check(self)


def _state(agent: tuple[int, int], direction: int, carrying: int, door: int,
           keys: list[tuple[int, int]]) -> list[int]:
    return [agent[0], agent[1], direction, carrying, door, *(c for k in keys for c in k)]


def systematic_states(layout: Layout) -> np.ndarray:
    """The agent at every accessible cell, facing each direction, at each stage of progress.

    Stages: no key; carrying each key in turn (the door locked); the door unlocked and open
    while carrying the red key, so both rooms and the doorway are accessible.
    """
    starts = list(layout.key_starts)
    left, right = layout.left_cells(), layout.right_cells()
    stages: list[tuple[int, int, list[tuple[int, int]]]] = [(-1, DOOR_LOCKED, left)]
    stages += [(color, DOOR_LOCKED, left) for color in range(len(KEY_COLORS))]
    stages.append((KEY_COLORS.index("red"), DOOR_OPEN, left + [layout.door] + right))
    rows = []
    for carrying, door, cells in stages:
        keys = [(-1, -1) if i == carrying else pos for i, pos in enumerate(starts)]
        for cell in cells:
            if cell in keys:
                continue
            rows.extend(_state(cell, d, carrying, door, keys) for d in range(4))
    return np.array(rows, dtype=np.int16).reshape(-1, STATE_SIZE)


def random_states(layout: Layout, count: int, rng: np.random.Generator) -> np.ndarray:
    """Random agent and key placements, a random carried key and a random door state.

    A locked door keeps the agent and the keys in the left room; a closed or open door lets
    them be on either side, and an open door lets the agent stand in the doorway. Keys never
    lie on the goal (minigrid cannot drop them there). Drawn for all samples at once.
    """
    cells = np.array(layout.left_cells() + layout.right_cells())
    in_left = np.arange(len(cells)) < len(layout.left_cells())
    on_goal = (cells == layout.goal).all(axis=1)
    door = rng.integers(3, size=count)  # DOOR_OPEN, DOOR_CLOSED, DOOR_LOCKED
    carrying = rng.integers(-1, len(KEY_COLORS), size=count)
    allowed = np.where((door == DOOR_LOCKED)[:, None], in_left[None], True)
    agent_score = np.where(allowed, rng.random((count, len(cells))), -1.0)
    agent = agent_score.argmax(axis=1)
    key_allowed = allowed & ~on_goal[None] & (np.arange(len(cells))[None] != agent[:, None])
    key_score = np.where(key_allowed, rng.random((count, len(cells))), -1.0)
    key_cells = np.argsort(-key_score, axis=1, kind="stable")[:, :len(KEY_COLORS)]
    states = np.empty((count, STATE_SIZE), dtype=np.int16)
    states[:, 0:2] = cells[agent]
    doorway = (door == DOOR_OPEN) & (rng.random(count) < 1.0 / (allowed.sum(axis=1) + 1))
    states[doorway, 0:2] = layout.door
    states[:, 2] = rng.integers(4, size=count)
    states[:, 3] = carrying
    states[:, 4] = door
    for color in range(len(KEY_COLORS)):
        pos = cells[key_cells[:, color]]
        pos[carrying == color] = -1
        states[:, 5 + 2 * color:7 + 2 * color] = pos
    return states


def collect_minigrid(config: MiniGridCollectConfig, show_progress: bool = True) -> Path:
    """Collect, label, render and write one DoorMultiKey dataset; returns its path."""
    from hypcli.envs.render import LayoutRenderer  # minigrid's tiles: not for the CLI's import

    if not config.seeds:
        raise ValueError("at least one seed is needed")
    per_seed = []
    for seed in config.seeds:
        layout = make_layout(seed, config.size)
        rng = np.random.default_rng([config.rng_seed, seed])
        states = np.concatenate([systematic_states(layout),
                                 random_states(layout, config.random_placements, rng)])
        per_seed.append((layout, states))
    total = sum(len(s) for _, s in per_seed)
    observations = np.empty((total, 3, 84, 84), dtype=np.uint8)
    labels = {name: np.empty(total, dtype=np.int8) for name in MINIGRID_SUBGOALS}
    all_states = np.empty((total, STATE_SIZE), dtype=np.int16)
    task_seed = np.empty(total, dtype=np.int32)
    start = 0
    with progress_bar(show_progress) as progress:
        task = progress.add_task("rendering states", total=total)
        for layout, states in per_seed:
            renderer = LayoutRenderer(layout, tile_size=config.tile_size, obs_size=84)
            table = predicate_table(states, layout)
            end = start + len(states)
            for name in MINIGRID_SUBGOALS:
                labels[name][start:end] = table[name]
            all_states[start:end] = states
            task_seed[start:end] = layout.task_seed
            for lo in range(0, len(states), RENDER_BATCH):
                chunk = states[lo:lo + RENDER_BATCH]
                observations[start + lo:start + lo + len(chunk)] = renderer.render(chunk)
                progress.advance(task, len(chunk))
            start = end
    state = {
        "agent_pos": all_states[:, 0:2].copy(),
        "agent_dir": all_states[:, 2].astype(np.int8),
        "carrying": all_states[:, 3].astype(np.int8),
        "door": all_states[:, 4].astype(np.int8),
        "key_pos": all_states[:, 5:11].reshape(-1, 3, 2).copy(),
        "task_seed": task_seed,
    }
    record = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(config).items()}
    record.pop("force")
    return write_dataset(config.out, domain="minigrid",
                         role="unlabeled" if config.unlabeled else "labeled",
                         env_id=DOORMULTIKEY_ID, seeds=list(config.seeds), config=record,
                         observations=observations, labels=labels, state=state, force=config.force)


def states_from_dataset(state: dict[str, np.ndarray]) -> np.ndarray:
    """Compact state vectors back from a dataset's per-sample state."""
    n = len(state["agent_dir"])
    return np.concatenate([state["agent_pos"], state["agent_dir"][:, None], state["carrying"][:, None],
                           state["door"][:, None], state["key_pos"].reshape(n, 6)],
                          axis=1).astype(np.int16)
