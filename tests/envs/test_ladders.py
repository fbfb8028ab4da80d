"""The ClimbDownLadder ground truth: the table against the game, labels, distances."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hypcli.envs.ladders import (BASE_ROOMS, LADDER_BASES, LADDER_ROOMS, LADDER_TOPS, LADDERS,
                                 NO_LADDER_ROOMS, ROOM_GROUPS, ROOM_ORDER, X_WINDOW, Y_WINDOW,
                                 Ladder, at_base, base_distance, labels, ladder_from,
                                 mean_termination_distance, termination_distance)
from hypcli.envs.montezuma import NUM_ROOMS, MontezumaSim, climb_down, ladder_probe
from hypcli.errors import HypError


@pytest.fixture(scope="module")
def sim() -> MontezumaSim:
    s = MontezumaSim()
    yield s
    s.close()


def test_table() -> None:
    assert BASE_ROOMS == (1, 4, 6, 9, 10, 11, 13, 19, 21, 22)
    assert LADDER_BASES[1] == ((21, 148), (77, 192), (133, 148))
    assert set(LADDER_TOPS) == {0, 1, 2, 3, 4, 5, 7, 11, 13, 14}
    assert NO_LADDER_ROOMS == (8, 12, 15, 16, 17, 18, 20, 23)
    assert sorted(LADDER_ROOMS + NO_LADDER_ROOMS) == list(range(NUM_ROOMS))
    assert {lad.base_room for lad in LADDERS if lad.pass_through} == {4, 11, 13}
    assert ladder_from(5, (77, 157)).base_room == 11
    with pytest.raises(HypError, match="no ladder top"):
        ladder_from(6, (77, 235))


def test_room_groups_are_nested_orders_of_ladder_rooms() -> None:
    for size, groups in enumerate(ROOM_GROUPS, start=1):
        for group in groups:
            assert len(set(group)) == size and 1 in group and set(group) <= set(LADDER_ROOMS)
    for k in range(1, len(ROOM_ORDER) + 1):  # the order walks through the first group of each size
        assert set(ROOM_ORDER[:k]) == set(ROOM_GROUPS[k - 1][0])


@pytest.mark.parametrize("ladder", LADDERS, ids=lambda lad: f"room{lad.top_room}@{lad.top}")
def test_climbing_down_reaches_the_listed_base(sim: MontezumaSim, ladder: Ladder) -> None:
    """From each ladder top, holding DOWN reaches the listed base (passes it, for pass-throughs)."""
    descent = climb_down(sim, ladder.top_room, ladder.top)
    bx, by = ladder.base
    if ladder.pass_through:
        passing = [p for p in descent.players if p.room == ladder.base_room
                   and X_WINDOW[0] <= p.x - bx <= X_WINDOW[1] and abs(p.y - by) <= Y_WINDOW]
        assert passing and passing[0].on_ladder
    else:
        end = descent.end
        assert descent.settled, descent.players[-3:]
        assert end.room == ladder.base_room
        assert at_base(end.room, end.x, end.y, end.standing), end
        assert ladder_probe(sim)  # and the game agrees: UP climbs back from there


def test_labels_window() -> None:
    bx, by = 77, 235
    dxs = np.arange(-8, 10)
    for dy in range(-4, 5):
        got = labels(np.full(len(dxs), 6), bx + dxs, np.full(len(dxs), by + dy), np.ones(len(dxs)))
        want = (dxs >= X_WINDOW[0]) & (dxs <= X_WINDOW[1]) & (abs(dy) <= Y_WINDOW)
        assert np.array_equal(got, want), dy
    assert not at_base(6, 77, 235, standing=False)  # on the ladder, jumping or falling
    assert not at_base(5, 77, 235, standing=True)  # room 5 has no base at that point
    assert not at_base(8, 77, 235, standing=True)
    assert at_base(1, 21, 148, True) and at_base(1, 77, 192, True) and at_base(1, 133, 148, True)


def test_labels_agree_with_the_game(sim: MontezumaSim) -> None:
    """Placed on floors around each base, the table and the UP-probe oracle agree."""
    waits = {4: 40, 13: 40, 21: 40}  # let the spiders walk away from the ladders
    checked = 0
    for room, bases in LADDER_BASES.items():
        for bx, by in bases:
            for dx in (-7, -4, -1, 0, 3, 5, 12):
                sim.load_room(room)
                for _ in range(waits.get(room, 0)):
                    sim.step(0)
                p = sim.place(bx + dx, by, settle=1)
                if not p.standing:
                    continue
                assert at_base(p.room, p.x, p.y, True) == ladder_probe(sim), (room, dx, p)
                checked += 1
    assert checked >= 60


def test_base_distance() -> None:
    d = base_distance(np.array([1, 1, 6, 8]), np.array([21, 70, 80, 77]), np.array([148, 190, 230, 235]))
    assert d[0] == 0 and d[1] == 7 + 2 and d[2] == 3 + 5 and math.isinf(d[3])


def test_termination_distance() -> None:
    same = termination_distance(6, 70, 235, target_room=6)
    assert same.in_target_room and same.distance == 7
    above = termination_distance(2, 77, 200, target_room=6)  # never left the room above
    assert not above.in_target_room and above.distance == (200 - 135) + (253 - 235)
    below = termination_distance(10, 77, 235, target_room=4)  # climbed past a pass-through base
    assert below.distance == (253 - 235) + (235 - 135)
    beside = termination_distance(5, 140, 235, target_room=6)
    assert beside.distance == (150 - 140) + (77 - 0)
    far = termination_distance(17, 77, 235, target_room=6)
    assert not far.in_target_room and math.isinf(far.distance)
    with pytest.raises(HypError, match="no ladder base"):
        termination_distance(1, 77, 235, target_room=8)
    with pytest.raises(HypError, match="unknown room"):
        termination_distance(40, 77, 235, target_room=6)


def test_mean_termination_distance_counts_only_scored_terminations() -> None:
    """Figure 3's measure: executions that did not fire, and terminations in a room that cannot
    be scored (infinite distance), are left out; with none left it is nan."""
    runs = [{"fired": True, "distance": 2.0}, {"fired": False, "distance": 0.0},
            {"fired": True, "distance": math.inf}, {"fired": True, "distance": 6.0}]
    assert mean_termination_distance(runs) == 4.0
    assert math.isnan(mean_termination_distance(runs[1:3]))
    assert math.isnan(mean_termination_distance([]))
