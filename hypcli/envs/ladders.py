"""Ground truth for ClimbDownLadder in level 1 of Montezuma's Revenge, in one place.

Everything that decides a label or scores a termination lives here: the ladder table,
the tolerance window, the Manhattan distance to the nearest base, and the distance of a
termination that happened in another room. Coordinates are the RAM's (x = RAM 42,
y = RAM 43; larger y is higher on screen).

Source of the table: ../shared/notes/montezuma.md, verified by climbing (tests/envs/
test_ladders.py climbs down from every top and checks it reaches the listed base). It agrees
with the ladder lists in the paper authors' public code (AnitadeMelloKoch/portable_options,
experiments/divdis_monte/core/monte_terminations.py) to within 1-3 px.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hypcli.envs.montezuma import NUM_ROOMS, check_room, pyramid_row
from hypcli.errors import HypError

Point = tuple[int, int]


@dataclass(frozen=True)
class Ladder:
    """One ladder: where ClimbDownLadder starts (top) and where it should end (base).

    `pass_through`: the base is also the top of a ladder going further down, so holding DOWN
    climbs past it without stopping (rooms 4, 11, 13).
    """

    top_room: int
    top: Point
    base_room: int
    base: Point
    pass_through: bool = False


LADDERS: tuple[Ladder, ...] = (
    Ladder(1, (21, 192), 1, (21, 148)),
    Ladder(1, (77, 235), 1, (77, 192)),  # base on a conveyor: the player drifts left
    Ladder(1, (133, 192), 1, (133, 148)),
    Ladder(0, (77, 235), 4, (77, 235), pass_through=True),
    Ladder(4, (77, 235), 10, (77, 235)),
    Ladder(2, (77, 235), 6, (77, 235)),
    Ladder(3, (77, 235), 9, (77, 235)),
    Ladder(5, (77, 157), 11, (77, 235), pass_through=True),
    Ladder(11, (77, 235), 19, (77, 235)),
    Ladder(7, (77, 235), 13, (77, 235), pass_through=True),
    Ladder(13, (77, 235), 21, (77, 235)),
    Ladder(14, (77, 160), 22, (77, 235)),
)

LADDER_BASES: dict[int, tuple[Point, ...]] = {}
LADDER_TOPS: dict[int, tuple[Point, ...]] = {}
for _ladder in LADDERS:
    LADDER_BASES[_ladder.base_room] = (*LADDER_BASES.get(_ladder.base_room, ()), _ladder.base)
    LADDER_TOPS[_ladder.top_room] = (*LADDER_TOPS.get(_ladder.top_room, ()), _ladder.top)
del _ladder

BASE_ROOMS: tuple[int, ...] = tuple(sorted(LADDER_BASES))
LADDER_ROOMS: tuple[int, ...] = tuple(sorted(set(LADDER_BASES) | set(LADDER_TOPS)))
NO_LADDER_ROOMS: tuple[int, ...] = tuple(r for r in range(NUM_ROOMS) if r not in LADDER_ROOMS)

# Tolerance window: positive when standing and x - bx in [X_WINDOW[0], X_WINDOW[1]] and
# |y - by| <= Y_WINDOW. Measured: the window in which pressing UP mounts the ladder.
X_WINDOW = (-4, 5)
Y_WINDOW = 2

# Where a room's exits are in RAM coordinates, for routing a termination in another room
# (the authors' convention): leaving through the top is at y=253, the bottom y=135,
# the left edge x=0, the right edge x=150.
EXIT_TOP_Y, EXIT_BOTTOM_Y, EXIT_LEFT_X, EXIT_RIGHT_X = 253, 135, 0, 150

# Room groups for "add labeled rooms one at a time" (Figure 2), from the paper authors' code:
# AnitadeMelloKoch/portable_options, experiments/divdis_monte/
# divdis_monte_classifier_ladder_down_rooms_train.py (`rooms_combinations`): for each number
# of training rooms, the room sets they trained on. Rooms 0, 2, 3, 5, 7 and 14 hold ladder
# tops only, so they add negatives (tops look like bases) but no positives.
ROOM_GROUPS: tuple[tuple[tuple[int, ...], ...], ...] = (
    ((1,),),
    ((0, 1), (1, 2)),
    ((1, 0, 4), (1, 2, 6)),
    ((1, 0, 4, 3), (1, 0, 4, 10), (1, 2, 6, 7)),
    ((1, 0, 4, 3, 9), (1, 0, 4, 10, 11), (1, 2, 6, 7, 13)),
    ((1, 0, 4, 3, 9, 10), (1, 0, 4, 10, 11, 5), (1, 0, 4, 10, 11, 19), (1, 2, 6, 7, 13, 21),
     (1, 2, 6, 7, 13, 11), (1, 2, 6, 7, 13, 14)),
    ((1, 0, 4, 3, 9, 10, 11), (1, 0, 4, 10, 11, 5, 19), (1, 0, 4, 10, 11, 5, 13),
     (1, 0, 4, 10, 11, 21, 13), (1, 0, 4, 10, 11, 19, 13), (1, 2, 6, 7, 13, 21, 22),
     (1, 2, 6, 7, 13, 11, 10), (1, 2, 6, 7, 13, 14, 22)),
)
# One room at a time: the first set of each size in ROOM_GROUPS is nested in the next, so it
# gives an order: room 1 first, then down the left of the pyramid.
ROOM_ORDER: tuple[int, ...] = (1, 0, 4, 3, 9, 10, 11)

# The paper's Figure 2 protocol, from the authors' classifier script: positive rooms are added in
# the order 1, 6, 10, 9, 21, 19, 22, each step with the negative rooms around it (2 above 6;
# 0 and 4 above 10; 3 above 9; 7 and 13 above 21; 5 and 11 above 19; 14 above 22). Together the
# seven steps cover all 16 ladder rooms.
PAPER_ROOM_STEPS: tuple[tuple[int, ...], ...] = (
    (1,), (2, 6), (0, 4, 10), (3, 9), (7, 13, 21), (5, 11, 19), (14, 22))


def labels(room: np.ndarray, x: np.ndarray, y: np.ndarray, standing: np.ndarray) -> np.ndarray:
    """ClimbDownLadder for arrays of states: standing inside the window of a base of its room."""
    room, x, y = (np.asarray(a, dtype=np.int64) for a in (room, x, y))
    positive = np.zeros(room.shape, dtype=bool)
    for r, bases in LADDER_BASES.items():
        in_room = room == r
        for bx, by in bases:
            dx = x - bx
            positive |= in_room & (dx >= X_WINDOW[0]) & (dx <= X_WINDOW[1]) & (np.abs(y - by) <= Y_WINDOW)
    return positive & np.asarray(standing, dtype=bool)


def at_base(room: int, x: int, y: int, standing: bool) -> bool:
    """ClimbDownLadder for one state."""
    return bool(labels(np.array([room]), np.array([x]), np.array([y]), np.array([standing]))[0])


def base_distance(room: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Manhattan distance |x-bx|+|y-by| to the nearest base in the same room (inf: no base)."""
    room, x, y = (np.asarray(a, dtype=np.int64) for a in (room, x, y))
    dist = np.full(room.shape, np.inf, dtype=np.float64)
    for r, bases in LADDER_BASES.items():
        in_room = room == r
        for bx, by in bases:
            dist = np.where(in_room, np.minimum(dist, np.abs(x - bx) + np.abs(y - by)), dist)
    return dist


def _vertical_neighbours() -> dict[tuple[int, int], str]:
    links: dict[tuple[int, int], str] = {}
    for ladder in LADDERS:
        if ladder.top_room != ladder.base_room:
            links[(ladder.top_room, ladder.base_room)] = "down"
            links[(ladder.base_room, ladder.top_room)] = "up"
    return links


_VERTICAL = _vertical_neighbours()


@dataclass(frozen=True)
class Termination:
    """Where an option stopped, scored against the bases of the room it was meant to reach.

    `in_target_room` False means it stopped in another room; `distance` is then routed through
    the exit between the two rooms when they are neighbours, and inf when they are not.
    """

    room: int
    x: int
    y: int
    target_room: int
    in_target_room: bool
    distance: float


def mean_termination_distance(executions: list[dict]) -> float:
    """Mean distance over the executions an option ended by firing, in a room that can be
    scored (finite distance); nan when there is none. Figure 3's measure, per cell and per seed."""
    d = np.array([e["distance"] for e in executions if e["fired"]], dtype=float)
    return float(d[np.isfinite(d)].mean()) if np.isfinite(d).any() else math.nan


def termination_distance(room: int, x: int, y: int, target_room: int) -> Termination:
    """Score one termination: Manhattan distance to the nearest base of `target_room`.

    In a neighbouring room, the distance runs to the exit towards the target room, then from
    the matching entry of the target room to its nearest base.
    """
    room, target_room = check_room(room), check_room(target_room)
    if target_room not in LADDER_BASES:
        raise HypError(f"room {target_room} has no ladder base to score terminations against")
    bases = LADDER_BASES[target_room]

    def nearest(px: int, py: int) -> float:
        return float(min(abs(px - bx) + abs(py - by) for bx, by in bases))

    if room == target_room:
        return Termination(room, x, y, target_room, True, nearest(x, y))
    direction = _VERTICAL.get((room, target_room))
    same_row = pyramid_row(room) == pyramid_row(target_room)
    if direction == "down":
        dist = abs(y - EXIT_BOTTOM_Y) + nearest(x, EXIT_TOP_Y)
    elif direction == "up":
        dist = abs(y - EXIT_TOP_Y) + nearest(x, EXIT_BOTTOM_Y)
    elif same_row and target_room == room + 1:
        dist = abs(x - EXIT_RIGHT_X) + nearest(EXIT_LEFT_X, y)
    elif same_row and target_room == room - 1:
        dist = abs(x - EXIT_LEFT_X) + nearest(EXIT_RIGHT_X, y)
    else:
        dist = math.inf
    return Termination(room, x, y, target_room, False, float(dist))


def ladder_from(top_room: int, top: Point) -> Ladder:
    """The ladder whose top is at `top` in `top_room`."""
    for ladder in LADDERS:
        if ladder.top_room == top_room and ladder.top == tuple(top):
            return ladder
    raise HypError(f"no ladder top at {tuple(top)} in room {top_room}")
