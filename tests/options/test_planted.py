"""Planted ensembles: one true member per subgoal, decoys that fire where their kind says."""

from __future__ import annotations

import numpy as np
import pytest

from hypcli.envs.doormultikey import DOOR_OPEN, DoorMultiKeyEnv, make_layout
from hypcli.envs.predicates import MINIGRID_SUBGOALS, predicate_table
from hypcli.errors import HypError
from hypcli.options.planted import (DECOY_KINDS, SEED0, PlantedTermination, parse_decoys,
                                    placement, planted_terminations)


def facing(layout, cell, state=None):
    """A state of `layout` where the agent stands left of `cell`, facing it (direction 0)."""
    s = (layout.start_state() if state is None else state).copy()
    s[0], s[1], s[2] = cell[0] - 1, cell[1], 0
    return s


def test_exactly_one_true_member_per_subgoal_placed_by_the_seed():
    tables = [placement(3, "mixed", seed) for seed in range(20)]
    for table in tables:
        assert set(table) == set(MINIGRID_SUBGOALS)
        for entry in table.values():
            kinds = [m["kind"] for m in entry["members"]]
            assert kinds.count("true") == 1 and kinds[entry["true"]] == "true"
    assert placement(3, "mixed", 7) == placement(3, "mixed", 7)
    places = {t["CollectRedKey"]["true"] for t in tables}
    assert places == {0, 1, 2}  # the seed moves the true member


def test_mixed_deals_every_kind_and_a_single_kind_fills_all_decoys():
    mixed = placement(3, "mixed", 0)
    dealt = [m["kind"] for e in mixed.values() for m in e["members"] if m["kind"] != "true"]
    assert sorted(set(dealt)) == sorted(DECOY_KINDS) and len(dealt) == 10
    shifted = placement(5, "shifted", 0)["GoToGoal"]["members"]
    assert [m["variant"] for m in shifted if m["kind"] == "shifted"] == [0, 1, 2, 3]
    assert placement(1, "never", 3)["OpenRedDoor"] == {"true": 0, "members": [{"kind": "true", "variant": 0}]}


def test_bad_kinds_and_sizes_are_one_line_errors():
    with pytest.raises(HypError, match="unknown decoy kind 'sideways'"):
        parse_decoys("location,sideways")
    with pytest.raises(HypError, match="at least 1 member"):
        placement(0, "mixed", 0)


def test_the_true_member_is_the_predicate_and_the_decoys_fire_where_their_kind_says():
    layout = make_layout(4)
    start = layout.start_state()
    carrying_red = start.copy()
    carrying_red[3], carrying_red[5:7] = 0, -1
    door_open = start.copy()
    door_open[4] = DOOR_OPEN
    states = np.stack([start, carrying_red, door_open])
    true = PlantedTermination("CollectRedKey", 0, "true", 0, layout)
    assert list(true.holds_many(states)) == list(predicate_table(states, layout)["CollectRedKey"])
    other = PlantedTermination("CollectRedKey", 1, "other", 0, layout)  # CollectGreenKey
    carrying_green = start.copy()
    carrying_green[3], carrying_green[7:9] = 1, -1
    assert other.holds(carrying_green) and not other.holds(carrying_red)
    never = PlantedTermination("OpenRedDoor", 1, "never", 0, layout)
    always = PlantedTermination("OpenRedDoor", 2, "always", 0, layout)
    assert not never.holds_many(states).any() and always.holds_many(states).all()
    # location: facing seed 0's red key cell (2, 2), in task 4 where the red key lies elsewhere
    loc = PlantedTermination("CollectRedKey", 1, "location", 0, layout)
    assert tuple(layout.key_starts[0]) != SEED0.key_starts[0]
    assert loc.holds(facing(layout, SEED0.key_starts[0]))
    assert not loc.holds(facing(layout, (3, 1)))
    door_loc = PlantedTermination("OpenRedDoor", 1, "location", 0, layout)
    assert door_loc.holds(facing(layout, SEED0.door)) and not door_loc.holds(door_open)
    # shifted: facing the cell left of the red key, never the key itself
    shifted = PlantedTermination("CollectRedKey", 1, "shifted", 0, layout)
    rx, ry = layout.key_starts[0]
    assert shifted.holds(facing(layout, (rx - 1, ry))) and not shifted.holds(facing(layout, (rx, ry)))
    assert not shifted.holds(carrying_red)
    goal_shift = PlantedTermination("GoToGoal", 1, "shifted", 0, layout)
    at_left_of_goal = start.copy()
    at_left_of_goal[0], at_left_of_goal[1] = layout.goal[0] - 1, layout.goal[1]
    assert goal_shift.holds(at_left_of_goal)
    assert PlantedTermination("GoToGoal", 1, "location", 0, layout).holds(at_left_of_goal)


def test_planted_terminations_answer_like_the_env_predicates_on_a_walk():
    env = DoorMultiKeyEnv(task_seed=5)
    env.reset()
    table = placement(3, "mixed", 1)
    terms = planted_terminations(env.layout, table)
    assert [t.name for t in terms[:3]] == ["CollectBlueKey/m0", "CollectBlueKey/m1", "CollectBlueKey/m2"]
    rng = np.random.default_rng(0)
    for _ in range(200):
        env.step(int(rng.integers(6)))
        s = env.get_state()
        truth = predicate_table(s[None], env.layout)
        for t in terms:
            if t.kind == "true":
                assert t.holds(s) == bool(truth[t.subgoal][0])
