"""Selection measures from an agent run's records: shares, accuracies, the right member."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from hypcli.envs.doormultikey import make_layout
from hypcli.experiments.reporting.selection import (MIN_EPISODES, balanced_accuracy, choice_perplexity,
                                                    chosen_and_best,
                                                    choices_figure, k_figure,
                                                    late_reward, reward_separates, right_pairs,
                                                    run_selection, selection_figure,
                                                    stays_most_from, steps_to)


def test_balanced_accuracy_is_the_mean_of_the_two_recalls():
    truth = np.array([1, 1, 1, 1, 0, 0], dtype=bool)
    pred = np.array([1, 1, 1, 0, 1, 0], dtype=bool)
    assert balanced_accuracy(pred, truth) == pytest.approx((3 / 4 + 1 / 2) / 2)
    assert balanced_accuracy(pred, np.ones(6, dtype=bool)) is None


def test_stays_most_from_is_the_choice_after_the_last_time_it_was_not_ahead():
    seq = np.array([1, 1, 0, 0, 0, 1, 0])  # member 0 right: ahead at choice 4, tied at 5
    starts = np.arange(7) * 100
    assert stays_most_from(seq, {0}, [0, 1], starts) == 600
    assert stays_most_from(seq[:5], {0}, [0, 1], starts[:5]) == 400
    assert stays_most_from(np.array([1, 1, 0]), {0}, [0, 1], starts[:3]) is None


def test_steps_to_is_the_end_of_the_first_run_of_episodes_that_averages_the_level():
    episodes = [[100, 0.0], [200, 1.0], [300, 1.0], [400, 1.0], [9000, 1.0]]
    assert steps_to(episodes, level=0.75, n=4) == 400
    assert steps_to(episodes, level=1.0, n=3) == 400
    assert steps_to(episodes, level=0.5, n=2) == 200
    assert steps_to([[100, 0.1]], level=0.8) is None


def fake_run(folder: Path, planted: dict | None, skill: list[int] | None = None) -> dict:
    """Two members of CollectRedKey on task 3: m0 true (carrying red), m1 never; m1 chosen first,
    m0 from env step 3000 on (or the executions' members `skill`)."""
    layout = make_layout(3)
    start = layout.start_state()
    carrying = start.copy()
    carrying[3], carrying[5:7] = 0, -1
    states = np.stack([start, carrying])
    np.savez(folder / "visited.npz", states=states, count=np.array([5, 2]),
             fires=np.array([[False, False], [True, False]]))
    skill = np.array(skill or [1, 1, 0, 0, 0, 0, 0, 0, 0, 0])
    np.savez(folder / "terminations.npz", skill=skill, steps=np.full(10, 10),
             env_step=np.arange(1, 11) * 1000, x=np.zeros(10), y=np.zeros(10), fired=np.zeros(10),
             truth=np.zeros(10))
    run = {"method": "planted" if planted else "divdis", "task_seed": 3, "seed": 0, "folder": folder,
           "config": {"grid_size": 8}, "summary": {"steps": 20_000},
           "records": {"skills": ["CollectRedKey/m0", "CollectRedKey/m1"], "choices": [8, 2],
                       "episodes": [[5000, 0.0]] + [[5000 + 500 * i, 0.9] for i in range(1, 21)]}}
    if planted:
        run["planted"] = planted
    return run


def test_run_selection_scores_shares_accuracy_and_the_right_member(tmp_path: Path):
    planted = {"CollectRedKey": {"true": 0, "members": [{"kind": "true", "variant": 0},
                                                        {"kind": "never", "variant": 0}]}}
    sel = run_selection(fake_run(tmp_path, planted))
    entry = sel["subgoals"]["CollectRedKey"]
    m0, m1 = entry["members"]
    assert (m0["right"], m1["right"]) == (True, False) and m1["kind"] == "never"
    assert m0["balanced_accuracy"] == 1.0 and m1["balanced_accuracy"] == 0.5
    assert m0["share"] == 0.8 and m1["share"] == 0.2
    # choices start at env steps 990, 1990, ..., 9990: all in the first 10,000-step window
    assert m0["share_by_window"] == [0.8, None]
    assert entry["right_tail_share"] == 1.0 and entry["most_chosen_is_right"]
    assert not entry["most_chosen_tied"]
    assert entry["stays_most_from"] == 4990  # its 3rd choice (the 5th in all) breaks the tie
    assert right_pairs([sel]) == [True]


def test_perfect_with_several_policies_has_nothing_to_select(tmp_path: Path):
    """The redundancy control's options are all the true predicate: no selection row or table."""
    run = fake_run(tmp_path, None)
    run["method"], run["config"]["policies"] = "perfect", 2
    run["records"]["skills"] = ["CollectRedKey/perfect", "CollectRedKey/perfect-p1"]
    assert run_selection(run) is None


def test_late_reward_is_the_mean_over_the_distinct_episodes_a_member_ran_in():
    skill, episode_of = np.array([0, 0, 1, 0]), np.array([0, 0, 1, 2])
    rewards = np.array([1.0, 0.0, 0.5])
    assert late_reward(skill, episode_of, rewards, [0]) == (0.75, 2)  # episode 0 counted once
    assert late_reward(skill, episode_of, rewards, [0, 1]) == (0.5, 3)
    assert late_reward(skill, episode_of, rewards, [2]) == (None, 0)


def test_reward_separates_only_with_enough_episodes_on_both_sides():
    many, few = MIN_EPISODES, MIN_EPISODES - 1
    assert reward_separates((0.9, many), [(0.7, many), (0.95, few)]) is True  # the few do not count
    assert reward_separates((0.9, many), [(0.85, many)]) is False  # a decoy another option makes up for
    assert reward_separates((0.9, few), [(0.0, many)]) is None
    assert reward_separates((0.9, many), [(0.0, few)]) is None


def test_run_selection_says_whether_reward_tells_the_members_apart(tmp_path: Path):
    """In the run's second half m0 runs in the rewarded episodes and m1 in the others: reward
    separates them; when both run in the same episodes it does not."""
    planted = {"CollectRedKey": {"true": 0, "members": [{"kind": "true", "variant": 0},
                                                        {"kind": "never", "variant": 0}]}}
    run = fake_run(tmp_path, planted)
    n = 2 * MIN_EPISODES
    run["records"]["episodes"] = [[10_000 + 100 * (i + 1), 0.9 if i % 2 == 0 else 0.0] for i in range(n)]
    ends = np.array([e[0] for e in run["records"]["episodes"]])
    np.savez(tmp_path / "terminations.npz", skill=np.arange(n) % 2, steps=np.full(n, 10), env_step=ends)
    entry = run_selection(run)["subgoals"]["CollectRedKey"]
    m0, m1 = entry["members"]
    assert (m0["late_reward"], m0["late_episodes"]) == (0.9, MIN_EPISODES)
    assert (m1["late_reward"], m1["late_episodes"]) == (0.0, MIN_EPISODES)
    assert entry["reward_separates"] is True and entry["right_late_reward"] == 0.9
    np.savez(tmp_path / "terminations.npz", skill=np.repeat([0, 1], n), steps=np.full(2 * n, 10),
             env_step=np.tile(ends, 2))
    assert run_selection(run)["subgoals"]["CollectRedKey"]["reward_separates"] is False
    assert right_pairs([run_selection(run)], separates=False) == [False]  # m1 chosen as often: not most chosen
    assert right_pairs([run_selection(run)], separates=True) == []


def test_run_selection_says_how_much_of_the_late_run_uses_a_subgoal(tmp_path: Path):
    """Another option (here GoToGoal's) runs in every late episode and CollectRedKey's members in
    a quarter of them: the subgoal's late use is 0.25, counted by episode, not by execution."""
    planted = {"CollectRedKey": {"true": 0, "members": [{"kind": "true", "variant": 0},
                                                        {"kind": "never", "variant": 0}]}}
    run = fake_run(tmp_path, planted)
    run["records"]["skills"].append("GoToGoal/m0")
    n = 4 * MIN_EPISODES
    run["records"]["episodes"] = [[10_000 + 100 * (i + 1), 0.9] for i in range(n)]
    ends = np.array([e[0] for e in run["records"]["episodes"]])
    crk = np.repeat(ends[: n // 4], 3) - 1  # three executions in each of the first quarter's episodes
    np.savez(tmp_path / "terminations.npz", skill=np.r_[np.full(n, 2), np.arange(len(crk)) % 2],
             steps=np.ones(n + len(crk), dtype=int), env_step=np.r_[ends, crk])
    sel = run_selection(run)
    assert sel["late_episodes"] == n and sel["subgoals"]["CollectRedKey"]["late_use"] == 0.25
    assert right_pairs([sel], used=True) == [] and len(right_pairs([sel], used=False)) == 1  # below USED


def test_learned_runs_call_the_most_accurate_member_right(tmp_path: Path):
    sel = run_selection(fake_run(tmp_path, None))
    assert [m["right"] for m in sel["subgoals"]["CollectRedKey"]["members"]] == [True, False]
    assert selection_figure([sel], tmp_path).is_file()


def test_a_learned_runs_wrong_choice_is_shown_with_its_accuracy_and_the_best(tmp_path: Path):
    """m1 (never fires: 0.5) is chosen 8 times of 10 over m0 (exact): the page says by how much."""
    from hypcli.experiments.reporting.pages import _selection
    from hypcli.experiments.reporting.report import selection_per_run, selection_rows, selection_support

    sel = run_selection(fake_run(tmp_path, None, [1] * 8 + [0] * 2))
    assert chosen_and_best(sel["subgoals"]["CollectRedKey"]) == (0.5, 1.0)
    supported, why = selection_support([sel])
    assert not supported and "below the best by 0.500 (one run) (at most 0.500)" in why
    learned = next(r for r in selection_rows([], [sel]) if r.claim == "Selection, learned ensembles")
    assert learned.verdict == "does not hold" and learned.measurement.startswith("divdis: the most chosen")
    assert learned.measurement.endswith("pooled, where reward separates the members: 0 of 0; where the "
                                        "subgoal is still used (in 0.5 of late episodes): 0 of 0")
    row = selection_per_run([sel])[0]["subgoals"]["CollectRedKey"]
    assert (row["accuracy"], row["best_accuracy"], row["right"]) == (0.5, 1.0, False)
    page = selection_per_run([sel])
    assert "CollectRedKey/m1 ✗ 0.500 (best 1.000), used" in "\n".join(_selection({"selection": page}))
    page[0]["subgoals"]["CollectRedKey"].update(accuracy=0.99987, best_accuracy=1.0)
    assert "CollectRedKey/m1 ✗ 0.9999 (best 1.0000), used" in "\n".join(_selection({"selection": page}))


def test_k_figure_draws_steps_to_the_level_against_k(tmp_path: Path):
    planted = {"CollectRedKey": {"true": 0, "members": [{"kind": "true", "variant": 0},
                                                        {"kind": "never", "variant": 0}]}}
    run = fake_run(tmp_path, planted)
    run["config"]["planted_k"] = 2
    path, rows = k_figure([run], tmp_path)
    assert path.is_file() and rows[0]["k"] == 2 and rows[0]["steps_to"] == 14500  # one 0.0 and nineteen 0.9 average 0.855


def test_the_selection_specs_plan_the_cells_the_issue_asks_for(tmp_path: Path):
    from hypcli.experiments.sweep.plan import plan
    from hypcli.experiments.sweep.spec import load_spec

    def agents(name: str) -> list[dict]:
        return [c.config for c in plan(load_spec(name, runs=tmp_path)) if c.stage.type == "run-agent"]

    planted = [c for c in agents("doormultikey-planted") if c["method"] == "planted"]
    assert {c["selection"] for c in planted} == {"ppo", "bandit"} and {c["decoys"] for c in planted} == {"mixed"}
    assert {c["task_seed"] for c in planted} == set(range(3, 10)) and {c["seed"] for c in planted} == {0, 1}
    assert len(planted) == 168 + 14 and {c["planted_k"] for c in planted} == {3}
    assert sum(c.get("bandit_discount", 1) != 1 for c in planted) == 14
    seeks = [c["dqn"].get("explorer_seeks_goal", True) for c in agents("doormultikey-planted")]
    assert seeks.count(False) == 14 + 3 * (14 + 28) + 14 + 28  # explorer alone; perfect and planted with the plain explorer (with and without raw advantages), and with epsilon from step 1 as well (with and without)
    decay = [c["dqn"].get("epsilon_from_reward", True) for c in agents("doormultikey-planted")]
    assert decay.count(False) == 14 + 28 + 14 + 2 * (14 + 28)  # perfect, planted and the discounted bandit, epsilon from step 1 (and the plain explorer, with and without raw advantages)
    raw = [c for c in agents("doormultikey-planted") if not c["ppo"].get("standardize_advantages", True)]
    assert len(raw) == 14 + 2 * (14 + 28)
    ks = [c for c in agents("doormultikey-planted-k") if c["method"] == "planted"]
    assert sorted({c["planted_k"] for c in ks}) == [2, 3, 5, 10] and len({c["task_seed"] for c in ks}) == 3
    redundancy = agents("doormultikey-redundancy")
    assert sorted({c["policies"] for c in redundancy}) == [1, 3] and len(redundancy) == 28
    paper = agents("doormultikey-paper-regime")
    assert {c["method"] for c in paper} == {"perfect", "flat-dqn", "flat-ppo", "cnn", "standard", "divdis"}
    assert len(paper) == 6 * 14 + 14


def test_runs_of_other_settings_get_their_own_figure5_line():
    from hypcli.experiments.reporting.labels import run_label

    assert run_label({"method": "perfect", "config": {"grid_size": 8}}) == "perfect"
    assert run_label({"method": "perfect", "config": {"policies": 3}}) == "perfect x3 policies"
    assert run_label({"method": "planted", "config": {"planted_k": 10, "selection": "bandit"}}) \
        == "planted K=10 bandit"
    assert run_label({"method": "planted", "config": {"selection": "bandit", "bandit_discount": 0.95}}) \
        == "planted K=3 bandit, discount 0.95"
    assert run_label({"method": "flat-dqn", "config": {"dqn": {"epsilon_end": 1.0}}}) == "explorer alone"
    assert run_label({"method": "flat-dqn", "config": {"dqn": {"epsilon_end": 0.01}}}) == "flat-dqn"
    assert run_label({"method": "perfect", "config": {"dqn": {"explorer_seeks_goal": False,
                                                              "epsilon_from_reward": False}}}) \
        == "perfect, plain explorer, epsilon from step 1"
    separate = {"learning": "separate", "dqn": {"epsilon_from_reward": False}}
    assert run_label({"method": "planted", "config": separate}) == "planted K=3, epsilon from step 1, separate learning"
    standardised = {"dqn": {"explorer_seeks_goal": False}, "ppo": {"standardize_advantages": True}}
    assert run_label({"method": "planted", "config": standardised}) \
        == "planted K=3, plain explorer, standardised advantages"
    assert run_label({"method": "planted", "config": {"ppo": {"standardize_advantages": False}}}) == "planted K=3"
    assert run_label({"method": "flat-dqn", "config": {"ppo": {"standardize_advantages": True}}}) == "flat-dqn"


def test_planted_far_above_perfect_is_not_read_as_near_it_and_names_perfects_failures():
    from hypcli.experiments.reporting.report import selection_rows

    def run(method: str, task: int, final: float) -> dict:
        return {"method": method, "task_seed": task, "seed": 0, "config": {"planted_k": 3},
                "summary": {"final_mean_reward": final}, "records": {"episodes": []}}

    def row(perfect: list[float], extra: list[dict] = ()):
        runs = [run("planted", t, 0.97) for t in (3, 4)] + [run("perfect", t, f)
                                                            for t, f in zip((3, 4), perfect)]
        return next(r for r in selection_rows(runs + list(extra), [])
                    if r.claim == "Planted K=3 against perfect")

    above = row([0.0, 0.98])
    assert above.verdict == "planted above perfect"
    assert "perfect fails where planted does not: task 3 seed 0" in above.measurement
    assert "task 4" not in above.measurement.split("does not:")[1]
    assert row([0.95, 0.98]).verdict == "holds"
    assert row([0.95, 0.98]).measurement.count("fails") == 0
    bandits = []  # each selection rule on a line of its own, the plain bandit apart from the discounted
    for t, discount, final in ((3, 1.0, 0.5), (3, 0.95, 0.9), (4, 0.95, 0.7)):
        bandits.append(run("planted", t, final))
        bandits[-1]["config"].update(selection="bandit", bandit_discount=discount)
    text = row([0.95, 0.98], bandits).measurement
    assert "with the bandit 0.500 (one run)" in text and "with the bandit, discount 0.95 0.800 ± 0.100" in text


def test_the_agents_table_keeps_a_selection_rule_or_k_on_its_own_row(tmp_path: Path):
    from hypcli.experiments.reporting.pages import agent_rows

    def run(config: dict) -> dict:
        return {"method": "planted", "task_seed": 3, "seed": 0, "config": config,
                "folder": str(tmp_path), "summary": {"steps": 10, "final_mean_reward": 0.5},
                "records": {"episodes": []}}

    rows = agent_rows([run({"planted_k": 3}), run({"planted_k": 3, "selection": "bandit"})], tmp_path)
    assert sorted(r["method"] for r in rows) == ["planted K=3", "planted K=3 bandit"]


def test_choice_perplexity_is_the_number_of_options_a_choice_is_spread_over():
    skill = np.r_[np.arange(4).repeat(5), np.full(20, 2)]  # window 1: four options evenly; window 2: one
    env_step = np.r_[np.arange(1, 21), np.arange(101, 121)]
    assert choice_perplexity(skill, env_step, 5, total=300, window=100) == pytest.approx([4.0, 1.0, None])
    two = choice_perplexity(np.array([0, 0, 0, 1]), np.array([1, 2, 3, 4]), 2, total=10, window=10)[0]
    assert two == pytest.approx(np.exp(-(0.75 * np.log(0.75) + 0.25 * np.log(0.25))))


def test_choices_figure_draws_runs_over_options_and_leaves_flat_runs_out(tmp_path: Path):
    run = fake_run(tmp_path, None)
    flat = dict(run, records=dict(run["records"], skills=["left", "right"]))
    assert choices_figure([flat], tmp_path) is None
    path = choices_figure([run, flat], tmp_path)
    rows = json.loads((tmp_path / "choices.json").read_text())["runs"]
    assert path.is_file() and len(rows) == 1 and rows[0]["options"] == len(run["records"]["skills"])


def test_a_member_tied_for_the_most_choices_is_not_right_and_the_tie_is_named(tmp_path: Path):
    planted = {"CollectRedKey": {"true": 0, "members": [{"kind": "true", "variant": 0},
                                                        {"kind": "never", "variant": 0}]}}
    entry = run_selection(fake_run(tmp_path, planted, [0] * 5 + [1] * 5))["subgoals"]["CollectRedKey"]
    assert entry["most_chosen_tied"] and not entry["most_chosen_is_right"]


def test_the_unrun_figure5_specs_put_option_agents_on_the_tile_torso_and_share_their_baselines(tmp_path: Path):
    """doormultikey-tasks, -paper-regime and -redundancy run every option agent and the flat DQN
    on the tile-id torso (flat-ppo has no DQN); the paper regime's perfect and flat cells and the
    redundancy control's one-policy cells are doormultikey-tasks cells, config for config, so
    `--reuse` copies them."""
    from hypcli.experiments.sweep.plan import plan
    from hypcli.experiments.sweep.spec import load_spec

    def agents(name: str) -> list:
        return [c for c in plan(load_spec(name, runs=tmp_path / name)) if c.stage.type == "run-agent"]

    def location_free(cell) -> str:
        return json.dumps({k: v for k, v in cell.config.items() if k != "out"}, sort_keys=True)

    specs = {name: agents(name) for name in ("doormultikey-tasks", "doormultikey-paper-regime", "doormultikey-redundancy")}
    for cells in specs.values():
        for cell in cells:
            assert cell.config["dqn"]["torso"] == ("frames" if cell.config["method"] == "flat-ppo" else "tiles")
    tasks = {location_free(c) for c in specs["doormultikey-tasks"] if not c.deps}
    baselines = [c for c in specs["doormultikey-paper-regime"] if not c.deps]
    assert len(baselines) == 42 and all(location_free(c) in tasks for c in baselines)
    single = [c for c in specs["doormultikey-redundancy"] if c.config["policies"] == 1]
    assert len(single) == 14 and all(location_free(c) in tasks for c in single)


def test_the_redundancy_row_sets_perfect_with_three_policies_against_one_and_the_ensembles():
    from hypcli.experiments.reporting.report import redundancy_row

    def run(method: str, task: int, final: float, policies: int = 1) -> dict:
        return {"method": method, "task_seed": task, "seed": 0, "config": {"policies": policies},
                "summary": {"final_mean_reward": final}}

    one = [run("perfect", 3, 0.3), run("perfect", 4, 0.9)]
    assert redundancy_row(one) == []  # no perfect with several policies: no row
    (row,) = redundancy_row(one + [run("perfect", 3, 0.9, 3), run("perfect", 4, 0.9, 3), run("standard", 3, 0.8)])
    assert row.verdict == "x3 above perfect"
    assert row.measurement.startswith("perfect x3 policies 0.900 ± 0.000, perfect 0.600 ± 0.300 over 2")
    assert "standard 0.800 (one run) against x3 0.900 (one run) on 1 of them" in row.measurement
    assert "divdis" not in row.measurement
    (row,) = redundancy_row(one + [run("perfect", 3, 0.32, 3), run("perfect", 4, 0.9, 3)])
    assert row.verdict == "no gain"
    (row,) = redundancy_row([run("perfect", 3, 0.3), run("perfect", 5, 0.9, 3)])
    assert row.verdict == "not run"
