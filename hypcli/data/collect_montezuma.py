"""`hyp collect montezuma`: ClimbDownLadder datasets from Montezuma's Revenge, labeled automatically.

Per room, from the room's anchor (loaded by the game's own room transition):

1. descents: every ladder ending in or starting from the room is climbed down from its top;
   after arriving at a base the player climbs a little way up and back down;
2. placements: the player is put at x offsets -k..+k around every base and top of the room
   (the arrival point in rooms without ladders) and takes a few random steps;
3. exploration: short random walks from those points, stopped on death or leaving the room.

Only states whose whole 4-frame stack belongs to the current trajectory, in the room being
collected, with the player alive are kept. Labels and distances come from hypcli.envs.ladders.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from hypcli.data.schema import write_dataset
from hypcli.envs.ladders import LADDER_BASES, LADDER_ROOMS, LADDER_TOPS, LADDERS, NO_LADDER_ROOMS
from hypcli.envs.ladders import base_distance, labels as ladder_labels
from hypcli.envs.montezuma import (CLIMB_MAX_STEPS, CLIMB_WAITS, DOWN, FIRE, LEFT, LEFTFIRE,
                                   MONTEZUMA_ID, NOOP, NUM_ROOMS, RIGHT, RIGHTFIRE, STACK,
                                   START_LIVES, UP, MontezumaSim, PlayerState, check_room,
                                   climb_down)
from hypcli.errors import HypError
from hypcli.progress import progress_bar
from hypcli.validation import Natural, Seed, check

EXPLORE_ACTIONS = np.array([NOOP, UP, DOWN, LEFT, RIGHT, FIRE, LEFTFIRE, RIGHTFIRE])
PLACEMENT_ACTIONS = np.array([NOOP, NOOP, UP, DOWN, LEFT, RIGHT])
ANCHOR_WAITS = (0, 15, 30, 45)  # anchors after this many NOOP steps: enemies in other places
REPEAT_ACTION = 0.75  # exploration keeps its previous action with this probability
CLIMB_UP_DOWN = (UP,) * 4 + (DOWN,) * 6  # after a descent: a little way up the ladder and back


@dataclass
class MontezumaCollectConfig:
    """Options of one `hyp collect montezuma` run."""

    rooms: list[int] | None = None
    """Rooms: '1', '1,0,4' or '3-9'.

    None: every ladder room (labeled) or every room (unlabeled)."""
    out: Path = Path("datasets/montezuma-labeled.h5")
    """Output HDF5 file."""
    unlabeled: bool = False
    """Mark the file as unlabeled (labels kept for evaluation only); rooms without ladders are
    allowed."""
    seed: Seed = 0
    """Seed of the placements and random walks."""
    offset: Natural = 14
    """Placements at x offsets -OFFSET..+OFFSET around each ladder base and top."""
    placement_steps: Natural = 6
    """Random steps recorded after each placement."""
    explore_episodes: Natural = 16
    """Random walks per room."""
    explore_steps: Natural = 40
    """Steps per random walk."""
    force: bool = False
    """Overwrite an existing output file."""

    def __post_init__(self) -> None:
        check(self)


def resolve_rooms(rooms: list[int] | None, unlabeled: bool) -> list[int]:
    """The rooms to collect, in order and without repeats; bad rooms raise a one-line HypError.

    Labeled data needs a ladder in the room (a base gives positives, a top hard negatives);
    unlabeled data may come from any level-1 room.
    """
    if rooms is None:
        return list(range(NUM_ROOMS)) if unlabeled else list(LADDER_ROOMS)
    chosen: list[int] = []
    for room in rooms:
        room = check_room(room)
        if not unlabeled and room not in LADDER_ROOMS:
            raise HypError(f"room {room} has no ladder, so it cannot give labeled ClimbDownLadder "
                           f"data (ladder rooms: {', '.join(map(str, LADDER_ROOMS))}); "
                           "use --unlabeled for it")
        if room not in chosen:
            chosen.append(room)
    if not chosen:
        raise HypError("no rooms given")
    return chosen


@dataclass
class RoomStats:
    """What was collected in one room."""

    room: int
    states: int = 0
    positives: int = 0
    descents: int = 0
    descents_settled: int = 0


class _Recorder:
    """A store of (stack, room, x, y, status, standing) for the states kept.

    The stacks go into one array sized for the most states a run can keep (`capacity`):
    pages that are never written cost no memory, and nothing is copied when it is written.
    """

    def __init__(self, capacity: int) -> None:
        self.stacks = np.empty((capacity, STACK, 84, 84), dtype=np.uint8)
        self.players: list[PlayerState] = []

    def __len__(self) -> int:
        return len(self.players)

    def add(self, sim: MontezumaSim, room: int) -> PlayerState:
        """Keep the sim's current state if it is clean; returns the player either way."""
        p = sim.player()
        if sim.stack_valid and p.room == room and not p.dying and p.lives == START_LIVES:
            sim.observation_into(self.stacks[len(self.players)])
            self.players.append(p)
        return p

    def observations(self) -> np.ndarray:
        """The kept stacks, (N, 4, 84, 84), a view."""
        return self.stacks[:len(self)]

    def arrays(self) -> dict[str, np.ndarray]:
        ps = self.players
        return {
            "room": np.array([p.room for p in ps], dtype=np.int16),
            "x": np.array([p.x for p in ps], dtype=np.int16),
            "y": np.array([p.y for p in ps], dtype=np.int16),
            "status": np.array([p.status for p in ps], dtype=np.uint8),
            "standing": np.array([p.standing for p in ps], dtype=bool),
        }


def _alive(p: PlayerState) -> bool:
    return not p.dying and p.lives == START_LIVES


def _waited_anchors(sim: MontezumaSim, room: int) -> list:
    """The room's anchor after each of ANCHOR_WAITS idle steps, keeping those where the player lives."""
    sim.load_room(room)
    found, waited = [], 0
    for wait in ANCHOR_WAITS:
        for _ in range(wait - waited):
            sim.step(NOOP)
        waited = wait
        if not _alive(sim.player()):
            break
        found.append(sim.clone())
    return found


def _points(sim: MontezumaSim, room: int) -> list[tuple[int, int]]:
    """Placement centres: the room's bases and tops, or where the player enters the room."""
    points = list(LADDER_BASES.get(room, ())) + list(LADDER_TOPS.get(room, ()))
    if not points:
        sim.load_room(room)
        p = sim.player()
        points = [(p.x, p.y)]
    return points


def max_states(rooms: list[int], config: MontezumaCollectConfig) -> int:
    """The most states collect_room can keep over `rooms` (each step keeps at most one)."""
    total = 0
    for room in rooms:
        ladders = sum(room in (lad.top_room, lad.base_room) for lad in LADDERS)
        points = max(1, len(LADDER_BASES.get(room, ())) + len(LADDER_TOPS.get(room, ())))
        total += ladders * (len(CLIMB_WAITS) * CLIMB_MAX_STEPS + len(CLIMB_UP_DOWN))
        total += points * (2 * config.offset + 1) * (1 + config.placement_steps)
        total += config.explore_episodes * (1 + config.explore_steps)
    return total


def collect_room(sim: MontezumaSim, room: int, config: MontezumaCollectConfig,
                 rng: np.random.Generator, rec: _Recorder) -> RoomStats:
    """Collect one room's states into `rec` (descents, placements, exploration)."""
    stats = RoomStats(room)
    start = len(rec)
    for ladder in LADDERS:
        if room not in (ladder.top_room, ladder.base_room):
            continue
        descent = climb_down(sim, ladder.top_room, ladder.top,
                             on_step=lambda s, _p: rec.add(s, room))
        stats.descents += 1
        stats.descents_settled += descent.settled
        if descent.settled and descent.end.room == room:
            for action in CLIMB_UP_DOWN:
                sim.step(action)
                if not _alive(rec.add(sim, room)):
                    break
    anchors = _waited_anchors(sim, room)
    points = _points(sim, room)
    for px, py in points:
        for dx in range(-config.offset, config.offset + 1):
            x = int(np.clip(px + dx, 2, 152))
            sim.restore(anchors[int(rng.integers(len(anchors)))])
            sim.place(x, py, settle=STACK)
            p = rec.add(sim, room)
            for _ in range(config.placement_steps):
                if not _alive(p) or p.room != room:
                    break
                sim.step(int(rng.choice(PLACEMENT_ACTIONS)))
                p = rec.add(sim, room)
    for _ in range(config.explore_episodes):
        px, py = points[int(rng.integers(len(points)))]
        x = int(np.clip(px + rng.integers(-config.offset, config.offset + 1), 2, 152))
        sim.restore(anchors[int(rng.integers(len(anchors)))])
        sim.place(x, py, settle=STACK)
        p = rec.add(sim, room)
        action = int(rng.choice(EXPLORE_ACTIONS))
        for _ in range(config.explore_steps):
            if not _alive(p) or p.room != room:
                break
            if rng.random() >= REPEAT_ACTION:
                action = int(rng.choice(EXPLORE_ACTIONS))
            sim.step(action)
            p = rec.add(sim, room)
    stats.states = len(rec) - start
    return stats


@dataclass
class CollectResult:
    """A written dataset and what went into it."""

    path: Path
    rooms: list[RoomStats] = field(default_factory=list)


def collect_montezuma(config: MontezumaCollectConfig, show_progress: bool = True) -> CollectResult:
    """Collect, label and write one Montezuma ClimbDownLadder dataset."""
    rooms = resolve_rooms(config.rooms, config.unlabeled)
    if Path(config.out).exists() and not config.force:
        raise HypError(f"{config.out} exists; pass --force to overwrite it")
    sim = MontezumaSim(seed=config.seed)
    rec = _Recorder(max_states(rooms, config))
    per_room: list[RoomStats] = []
    try:
        with progress_bar(show_progress) as progress:
            task = progress.add_task("collecting rooms", total=len(rooms))
            for room in rooms:
                rng = np.random.default_rng([config.seed, room])
                per_room.append(collect_room(sim, room, config, rng, rec))
                progress.update(task, advance=1, info=f"room {room}: {len(rec)} states")
    finally:
        sim.close()
    if not len(rec):
        raise HypError("no states were collected; raise --explore-episodes or --offset")
    cols = rec.arrays()
    positive = ladder_labels(cols["room"], cols["x"], cols["y"], cols["standing"])
    start = 0
    for stats in per_room:
        stats.positives = int(positive[start:start + stats.states].sum())
        start += stats.states
    state = {
        "room": cols["room"], "x": cols["x"], "y": cols["y"], "status": cols["status"],
        "distance": base_distance(cols["room"], cols["x"], cols["y"]).astype(np.float32),
    }
    record = {k: (str(v) if isinstance(v, Path) else v) for k, v in asdict(config).items()}
    record.pop("force")
    record["rooms"] = rooms
    record["rooms_without_ladders"] = [r for r in rooms if r in NO_LADDER_ROOMS]
    path = write_dataset(config.out, domain="montezuma",
                         role="unlabeled" if config.unlabeled else "labeled",
                         env_id=MONTEZUMA_ID, seeds=[config.seed], config=record,
                         observations=rec.observations(),
                         labels={"ClimbDownLadder": positive.astype(np.int8)},
                         state=state, force=config.force)
    return CollectResult(path=path, rooms=per_room)
