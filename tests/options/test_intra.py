"""Intra-option learning: every option learns from every step, with the target of its formula."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.predicates import predicate_table
from hypcli.errors import HypError
from hypcli.options import DQNConfig, OptionSet, PredicateTermination
from hypcli.options.frames import GridFrames
from hypcli.options.pfrl_util import import_pfrl
from hypcli.options.train import evaluate_option

FAST = DQNConfig(lr=1e-3, epsilon_decay_steps=1500, replay_start_size=200)


def two_options(env: DoorMultiKeyEnv, learning: str, config: DQNConfig = FAST) -> OptionSet:
    terms = [PredicateTermination(s, env.layout) for s in ("CollectRedKey", "GoToGoal")]
    return OptionSet(terms, config, 7, GridFrames(env.renderer), 20, learning)


def _run_only_go_to_goal(options: OptionSet, env: DoorMultiKeyEnv, steps: int) -> None:
    done = 0
    while done < steps:
        env.reset()
        done += options.execute(1, env, env.get_state(), learn=True).steps


def test_an_option_learns_from_steps_another_option_takes() -> None:
    """Only GoToGoal ever runs (acting at random for the first 1500 steps); with intra-option
    learning CollectRedKey still learns to pick up the key."""
    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=0)
    options = two_options(env, "intra")
    _run_only_go_to_goal(options, env, 4000)
    ev = evaluate_option(options.options[0], env, 50, 0.05, np.random.default_rng(0))
    assert ev["fired"].mean() >= 0.8


def test_a_separate_dqn_learns_nothing_from_steps_another_option_takes() -> None:
    """With separate DQNs, GoToGoal's steps (past the replay start, so it updates) reach neither
    CollectRedKey's replay nor its network: that option stays as it began, which does not pick
    up the key, however long GoToGoal runs."""
    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=0)
    options = two_options(env, "separate")
    collect, go_to_goal = options.learner.agents
    before = {k: v.clone() for k, v in collect.model.state_dict().items()}
    _run_only_go_to_goal(options, env, 2 * FAST.replay_start_size)
    assert len(collect.replay_buffer) == 0 and len(go_to_goal.replay_buffer) >= 2 * FAST.replay_start_size
    assert go_to_goal.optim_t > 0  # GoToGoal did learn
    assert all(torch.equal(v, before[k]) for k, v in collect.model.state_dict().items())
    ev = evaluate_option(options.options[0], env, 50, 0.05, np.random.default_rng(0))
    assert ev["fired"].mean() < 0.8


def test_td_errors_follow_the_intra_option_target() -> None:
    """TD error = Q_o(s, a) - (r_o + gamma (1 - done_o) max Q'_o(s')), r_o = 1 when o fires in s'
    else the count bonus, done_o = fired or task end; counted only where o did not hold in s."""
    torch.manual_seed(0)
    env = DoorMultiKeyEnv(task_seed=3)
    env.reset(seed=3)
    learner = two_options(env, "intra", DQNConfig(gamma=0.7)).learner
    for p in learner.target.parameters():
        p.data.normal_()
    rng = np.random.default_rng(0)
    batch = []
    for i in range(6):
        env.reset()
        state = env.get_state()
        action = int(rng.integers(7))
        env.step(action)
        next_state = env.get_state()
        fires = np.array([i % 2 == 0, i == 3])
        batch.append({"state": state, "action": action, "next_state": next_state, "reward": 0.01 * i,
                      "is_state_terminal": i == 5, "holds": np.array([i == 1, False]), "fires": fires})
    with torch.no_grad():
        errors, counts = learner.td_errors(batch)
    frames = lambda key: torch.from_numpy(env.renderer.render(np.stack([t[key] for t in batch])))  # noqa: E731
    with torch.no_grad():
        q, q_next = learner.model(frames("state")), learner.target(frames("next_state"))
    for b, t in enumerate(batch):
        for o in range(2):
            fired = bool(t["fires"][o])
            reward = 1.0 if fired else t["reward"]
            done = fired or t["is_state_terminal"]
            expected = float(q[b, o, t["action"]]) - (reward + 0.7 * (not done) * float(q_next[b, o].max()))
            assert float(errors[b, o]) == pytest.approx(expected, rel=1e-5, abs=1e-5)
            assert bool(counts[b, o]) == (not t["holds"][o])


def test_execution_shows_the_learner_every_options_termination() -> None:
    """Each step reaches the learner with both options' hypotheses before and after it."""
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    env.reset()
    options = two_options(env, "intra")
    seen = []
    options.learner.observe = lambda *args: seen.append(args)
    ex = options.execute(1, env, env.get_state(), learn=True)
    assert len(seen) == ex.steps
    for index, state, action, next_state, holds, fires, bonus, terminated, cut in seen:
        truth = predicate_table(np.stack([state, next_state]), env.layout)
        assert index == 1 and bonus == 0.0
        assert holds.tolist() == [truth["CollectRedKey"][0], truth["GoToGoal"][0]]
        assert fires.tolist() == [truth["CollectRedKey"][1], truth["GoToGoal"][1]]


def test_count_bonus_decays_with_visits() -> None:
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    options = two_options(env, "intra", DQNConfig(count_bonus=0.5))
    state = env.layout.start_state()
    assert [options.bonus(state) for _ in range(4)] == pytest.approx([0.5, 0.5 / 2 ** 0.5, 0.5 / 3 ** 0.5, 0.25])


@pytest.mark.parametrize("count_over, second_visit", [("frame", 0.5), ("pose", 0.5 / 2 ** 0.5)])
def test_count_bonus_over_frames_or_poses(count_over: str, second_visit: float) -> None:
    """Moving a key makes a new frame but not a new pose."""
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    options = two_options(env, "intra", DQNConfig(count_bonus=0.5, count_over=count_over))
    state = env.layout.start_state()
    moved = state.copy()
    moved[5:7] = (9, 9)
    assert options.bonus(state) == pytest.approx(0.5)
    assert options.bonus(moved) == pytest.approx(second_visit)


def test_unknown_count_over_is_refused() -> None:
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    with pytest.raises(HypError, match="count_over 'pixels'"):
        two_options(env, "intra", DQNConfig(count_over="pixels"))


@pytest.mark.parametrize("learning", ["intra", "separate"])
def test_option_set_save_load_resumes_identically(tmp_path: Path, learning: str) -> None:
    """Saved mid-training and loaded into a fresh set, the options go on exactly as the original
    (epsilon's decay included, which starts at each option's first reward)."""
    pfrl = import_pfrl()
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    config = DQNConfig(replay_start_size=50, epsilon_decay_steps=300, count_bonus=0.1)

    def run(options: OptionSet, steps: int) -> list[int]:
        env.reset(seed=3)
        out, done = [], 0
        while done < steps:
            ex = options.execute(done % 2, env, env.get_state(), learn=True)
            done += ex.steps
            out.append(int(ex.state.sum()))
            env.reset()
        return out

    pfrl.utils.set_random_seed(0)
    original = two_options(env, learning, config)
    run(original, 300)
    learner = original.learner
    explorers = learner.explorers if learning == "intra" else [a.explorer for a in learner.agents]
    saved_rewards = [e.rewarded_at for e in explorers]
    assert any(r is not None for r in saved_rewards)  # the snapshot holds a first reward
    original.save(tmp_path / "snap")
    pfrl.utils.set_random_seed(1)
    after_original = run(original, 300)
    fresh = two_options(env, learning, config)
    fresh.load(tmp_path / "snap")
    loaded = fresh.learner.explorers if learning == "intra" else [a.explorer for a in fresh.learner.agents]
    assert [e.rewarded_at for e in loaded] == saved_rewards
    pfrl.utils.set_random_seed(1)
    assert run(fresh, 300) == after_original


def test_epsilon_from_reward_holds_until_the_first_reward() -> None:
    """With `epsilon_from_reward` an option's epsilon stays at its start until a step reaches its
    subgoal (from a state where it did not hold), then decays over its own steps from there;
    without it, pfrl's decay runs from the first step."""
    from hypcli.options.dqn import RewardHeldEpsilonGreedy

    env = DoorMultiKeyEnv(task_seed=3)
    env.reset(seed=3)
    config = DQNConfig(epsilon_decay_steps=100, replay_start_size=10_000, epsilon_from_reward=True)
    learner = two_options(env, "intra", config).learner
    assert all(isinstance(e, RewardHeldEpsilonGreedy) for e in learner.explorers)
    state = env.get_state()
    step = lambda index, fires, holds=(False, False): learner.observe(  # noqa: E731
        index, state, 0, state, np.array(holds), np.array(fires), 0.0, False, False)
    for _ in range(50):
        step(0, (False, False))
    step(0, (False, True), holds=(False, True))  # GoToGoal held already: no reward for it
    assert [e.compute_epsilon(s) for e, s in zip(learner.explorers, learner.option_steps)] == [1.0, 1.0]
    step(0, (False, True))  # option 0 ran, option 1 reached its subgoal: option 1 is rewarded
    assert learner.explorers[0].rewarded_at is None and learner.explorers[1].rewarded_at == 0
    for _ in range(5):
        step(1, (False, False))
    assert learner.explorers[0].compute_epsilon(int(learner.option_steps[0])) == 1.0
    assert learner.explorers[1].compute_epsilon(int(learner.option_steps[1])) == pytest.approx(1 - 0.99 * 5 / 100)
    plain = two_options(env, "intra", DQNConfig(epsilon_decay_steps=100, epsilon_from_reward=False)).learner.explorers[0]
    assert type(plain).__name__ == "LinearDecayEpsilonGreedy" and plain.compute_epsilon(50) == pytest.approx(0.505)
    held = RewardHeldEpsilonGreedy(1.0, 0.0, 10, lambda: 7)
    held.rewarded(3)
    held.rewarded(5)  # only the first reward starts the decay
    assert held.compute_epsilon(8) == pytest.approx(0.5) and held.compute_epsilon(20) == 0.0
    np.random.seed(0)
    draws = np.random.rand(20) < 0.5
    np.random.seed(0)
    assert [held.select_action(8, lambda: 1) for _ in range(20)] == [7 if d else 1 for d in draws]


def test_epsilon_rewards_starts_the_decay_at_that_reward() -> None:
    """With `epsilon_rewards=3` the third reward starts the decay, for the options' explorers as
    built from the config; a snapshot keeps the count, so a resumed explorer goes on counting."""
    from hypcli.options.checkpoint import explorer_state, load_explorer_state
    from hypcli.options.dqn import epsilon_greedy

    held = epsilon_greedy(DQNConfig(epsilon_decay_steps=10, epsilon_end=0.0, epsilon_rewards=3), 4)
    held.rewarded(2)
    held.rewarded(4)
    assert held.rewarded_at is None and held.compute_epsilon(9) == 1.0
    saved = explorer_state(held)
    assert saved == {"epsilon": 1.0, "rewards": 2, "rewarded_at": None}
    fresh = epsilon_greedy(DQNConfig(epsilon_decay_steps=10, epsilon_end=0.0, epsilon_rewards=3), 4)
    load_explorer_state(fresh, saved)
    fresh.rewarded(6)
    held.rewarded(6)
    assert fresh.rewarded_at == held.rewarded_at == 6
    assert fresh.compute_epsilon(11) == pytest.approx(0.5) and fresh.compute_epsilon(17) == 0.0
    with pytest.raises(HypError, match="epsilon_rewards must be an integer >= 1, not 0"):
        DQNConfig(epsilon_rewards=0)


def test_epsilon_from_reward_for_separate_dqns_and_the_flat_dqn() -> None:
    """Separate DQNs start an option's decay at its own first reward; the flat DQN at the
    first task reward."""
    from hypcli.agent import AgentConfig, HierarchicalAgent

    env = DoorMultiKeyEnv(task_seed=3)
    env.reset(seed=3)
    config = DQNConfig(epsilon_decay_steps=100, replay_start_size=10_000, epsilon_from_reward=True)
    learner = two_options(env, "separate", config).learner
    state = env.get_state()
    for fires in ((False, False), (True, False), (True, False)):
        learner.act(0, state, explore=True)
        learner.observe(0, state, 0, state, np.zeros(2, bool), np.array(fires), 0.0, False, False)
    assert [a.explorer.rewarded_at for a in learner.agents] == [2, None]

    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=3, size=6, max_steps=60)
    env.reset(seed=3)
    agent = HierarchicalAgent(AgentConfig(method="flat-dqn", out=Path("unused"), task_seed=3, grid_size=6,
                                          steps=4000, max_episode_steps=60, dqn=config), env)
    agent.train(4000, show_progress=False)
    rewarded = [e[0] for e in agent.records.episodes if e[1] > 0]
    assert rewarded, "no episode reached the goal; pick a longer run"
    assert agent.controller.explorer.rewarded_at is not None
    assert agent.controller.explorer.rewarded_at <= rewarded[0]


def test_remembered_tile_tables_leave_the_learning_bit_identical(monkeypatch: pytest.MonkeyPatch) -> None:
    """Options on the tile torso learn to the same weights and actions whether the torso
    reuses its tables between weight changes or rebuilds them every call."""
    from hypcli.options.networks import TileTorso

    def run() -> tuple[list[int], dict]:
        import_pfrl().utils.set_random_seed(0)
        env = DoorMultiKeyEnv(task_seed=3, size=6)
        options = two_options(env, "intra", DQNConfig(replay_start_size=50, epsilon_decay_steps=200,
                                                      epsilon_from_reward=False, torso="tiles",
                                                      target_update_interval=40))
        ends, done = [], 0
        while done < 500:
            env.reset()
            ex = options.execute(done % 2, env, env.get_state(), learn=True)
            done += ex.steps
            ends.append(int(ex.state.sum()))
        return ends, options.learner.model.state_dict()

    remembered = run()
    monkeypatch.setattr(TileTorso, "tables_now", TileTorso.tables)
    rebuilt = run()
    assert remembered[0] == rebuilt[0]
    for name, value in remembered[1].items():
        assert torch.equal(value, rebuilt[1][name]), name
