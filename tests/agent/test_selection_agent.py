"""Planted ensembles, the member bandit and policy copies inside the agent, and their records."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

from hypcli.agent import AgentConfig, HierarchicalAgent, Records, run_agent
from hypcli.agent.bandit import MemberBandit
from hypcli.agent.visits import VisitCountingEnv, load_visited
from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.predicates import MINIGRID_SUBGOALS
from hypcli.errors import HypError
from hypcli.experiments.reporting.plots import find_agent_runs
from hypcli.experiments.reporting.selection import run_selection
from hypcli.options import DQNConfig
from hypcli.options.pfrl_util import import_pfrl
from hypcli.options.planted import placement, planted_terminations

sys.path.insert(0, str(Path(__file__).parent))
from oracle import PlannerSkill  # noqa: E402

TINY_DQN = DQNConfig(replay_start_size=100, epsilon_decay_steps=500)


def tiny(method: str, out: Path, steps: int = 400, seed: int = 0, **kw) -> AgentConfig:
    return AgentConfig(method=method, out=out, task_seed=3, grid_size=6, steps=steps, seed=seed,
                       timeout=10, max_episode_steps=50, dqn=TINY_DQN, **kw)


@pytest.fixture(scope="module")
def planted_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("planted") / "run"
    return run_agent(tiny("planted", out, steps=600, seed=2), show_progress=False)


def test_planted_run_records_the_placement_and_every_members_answers(planted_run: Path) -> None:
    run = json.loads((planted_run / "run.json").read_text())
    records = json.loads((planted_run / "records.json").read_text())
    assert run["planted"] == placement(3, "mixed", 2)
    assert records["skills"] == [f"{s}/m{m}" for s in MINIGRID_SUBGOALS for m in range(3)]
    visited = load_visited(planted_run)
    assert visited is not None and visited["fires"].shape == (len(visited["states"]), 15)
    assert visited["count"].sum() >= 600  # every step, and every reset
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    terms = planted_terminations(env.layout, run["planted"])
    for j, term in enumerate(terms):
        assert (visited["fires"][:, j] == term.holds_many(visited["states"])).all()
    # choice masking: the `always` members are never chosen
    always = [i for i, t in enumerate(terms) if t.kind == "always"]
    assert always and all(records["choices"][i] == 0 for i in always)


def test_selection_of_a_planted_run_names_the_true_members(planted_run: Path) -> None:
    (run,) = find_agent_runs(planted_run)
    sel = run_selection(run)
    assert sel["k"] == 3 and sel["method"] == "planted"
    for subgoal, entry in sel["subgoals"].items():
        true = run["planted"][subgoal]["true"]
        assert [m["right"] for m in entry["members"]] == [i == true for i in range(3)]
        assert entry["choices"] == sum(m["choices"] for m in entry["members"])
        if entry["choices"]:
            assert sum(m["share"] for m in entry["members"]) == pytest.approx(1.0)
        acc = entry["members"][true]["balanced_accuracy"]
        assert acc is None or acc == 1.0  # the true predicate is exact wherever both classes occur


def test_policy_copies_give_every_termination_several_options(tmp_path: Path) -> None:
    out = run_agent(tiny("perfect", tmp_path / "p3", steps=300, policies=3), show_progress=False)
    skills = json.loads((out / "records.json").read_text())["skills"]
    assert skills[:3] == ["CollectBlueKey/perfect", "CollectBlueKey/perfect-p1", "CollectBlueKey/perfect-p2"]
    assert len(skills) == 15
    (run,) = find_agent_runs(out)
    sel = run_selection(run)  # copies are equally accurate, so each is right
    assert sel is None or all(m["right"] for e in sel["subgoals"].values() for m in e["members"]
                              if m["balanced_accuracy"] is not None)


def test_a_planted_ensemble_of_one_member_is_perfect_record_for_record(tmp_path: Path) -> None:
    """K=1 holds only the true member, so a sweep over K takes perfect's runs as its K=1."""
    def records(method: str) -> dict:
        out = run_agent(tiny(method, tmp_path / method, steps=800, planted_k=1), show_progress=False)
        return json.loads((out / "records.json").read_text())

    perfect, planted = records("perfect"), records("planted")
    assert [s.split("/")[0] for s in perfect["skills"]] == [s.split("/")[0] for s in planted["skills"]]
    assert len(perfect["episodes"]) > 3
    assert (perfect["choices"], perfect["episodes"]) == (planted["choices"], planted["episodes"])


def test_bandit_controller_chooses_subgoals_and_records_members(tmp_path: Path) -> None:
    out = run_agent(tiny("planted", tmp_path / "b", steps=400, selection="bandit"), show_progress=False)
    records = json.loads((out / "records.json").read_text())
    assert len(records["choices"]) == 15 and sum(records["choices"]) > 0
    run = json.loads((out / "run.json").read_text())
    assert run["config"]["selection"] == "bandit"
    scored = np.add(run["bandit"]["successes"], run["bandit"]["failures"])
    assert len(scored) == 15 and (scored <= np.array(records["choices"])).all() and scored.sum() > 0


def test_bandit_learns_the_member_that_leads_to_reward() -> None:
    """Competent skills (planners), two per subgoal: the true one, and a decoy that plans to
    another subgoal (CollectGreenKey in CollectRedKey's place: a dead end). The bandit ends
    up running the true member, and the agent solves the task. Seeds 0-2 on an AMD EPYC,
    5,000 steps: the true member's mean 0.35-0.47 against the decoy's 0.007-0.019, and 0.94 over
    the last 20 episodes from 4,000 steps on (0.41-0.80 at 3,000)."""
    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=3, size=6, max_steps=100)
    env.reset()
    config = AgentConfig(method="planted", out=Path("unused"), grid_size=6, planted_k=2,
                         selection="bandit", mask=False)
    agent = HierarchicalAgent(config, env)
    decoy_of = {"CollectBlueKey": "CollectGreenKey", "CollectGreenKey": "CollectBlueKey",
                "CollectRedKey": "CollectGreenKey", "OpenRedDoor": "CollectBlueKey",
                "GoToGoal": "CollectBlueKey"}
    skills = []
    for subgoal in MINIGRID_SUBGOALS:
        true = agent.planted[subgoal]["true"]
        for m in range(2):
            skill = PlannerSkill(subgoal if m == true else decoy_of[subgoal], env)
            skill.name = f"{subgoal}/m{m}"
            skills.append(skill)
    agent.skills = skills
    agent.records = Records([s.name for s in skills])
    agent.bandit = MemberBandit([s.name for s in skills], seed=0)
    agent.train(5000, show_progress=False)
    true_red = 2 * MINIGRID_SUBGOALS.index("CollectRedKey") + agent.planted["CollectRedKey"]["true"]
    means = agent.bandit.means()
    assert means[true_red] > means[true_red ^ 1] + 0.2
    assert np.mean([e[1] for e in agent.records.episodes[-20:]]) > 0.7


@pytest.mark.parametrize("kw,words", [
    ({"method": "flat-ppo", "selection": "bandit"}, "no options for a bandit"),
    ({"method": "planted", "bandit_discount": 0.9}, "applies to selection bandit only"),
    ({"method": "planted", "selection": "greedy"}, "unknown selection 'greedy'"),
    ({"method": "planted", "decoys": "sideways"}, "unknown decoy kind 'sideways'"),
    ({"method": "planted", "classifiers": Path("somewhere")}, "drop --classifiers"),
    ({"method": "perfect", "policies": 0}, "policies must be an integer >= 1"),
])
def test_bad_settings_are_one_line_errors(kw: dict, words: str) -> None:
    env = VisitCountingEnv(task_seed=3, size=6)
    env.reset()
    with pytest.raises(HypError, match=words):
        HierarchicalAgent(AgentConfig(out=Path("unused"), grid_size=6, **kw), env)


def test_run_agent_cli_takes_the_planted_settings(tmp_path: Path, monkeypatch, capsys) -> None:
    sys.path.insert(0, str(Path(__file__).parents[1]))
    from cli_in_process import hyp

    code, _, err = hyp(monkeypatch, capsys, "run-agent", "--method", "planted", "--decoys", "askew",
                       "--out", tmp_path / "a", "--quiet")
    assert code == 2 and len(err.strip().splitlines()) == 1 and "unknown decoy kind 'askew'" in err
    code, out, err = hyp(monkeypatch, capsys, "run-agent", "--method", "planted", "--planted-k", "2",
                         "--decoys", "never", "--selection", "bandit", "--steps", "200",
                         "--task-seed", "3", "--out", tmp_path / "b", "--quiet")
    assert code == 0, err
    run = json.loads((tmp_path / "b" / "run.json").read_text())
    assert run["config"]["planted_k"] == 2 and run["config"]["selection"] == "bandit"
    assert {m["kind"] for e in run["planted"].values() for m in e["members"]} == {"true", "never"}


def test_an_agent_on_an_env_that_counts_no_visits_writes_no_visited_states(tmp_path: Path) -> None:
    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=3, size=6, max_steps=50)
    env.reset()
    agent = HierarchicalAgent(tiny("perfect", tmp_path / "x"), env)
    agent.train(100, show_progress=False)
    agent.save_records(tmp_path)
    assert (tmp_path / "records.json").is_file() and not (tmp_path / "visited.npz").exists()
