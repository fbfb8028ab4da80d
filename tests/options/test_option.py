"""Options: termination protocol, DQN learning on a perfect hypothesis, lean replay, train-options."""

from __future__ import annotations

import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.layout import STATE_SIZE
from hypcli.envs.predicates import MINIGRID_SUBGOALS, predicate_table
from hypcli.errors import HypError
from hypcli.options import DQNConfig, OptionSet, PredicateTermination, classifier_terminations
from hypcli.options.doormultikey import make_options
from hypcli.options.pfrl_util import import_pfrl
from hypcli.options.frames import GridFrames
from hypcli.options.train import TrainOptionsConfig, evaluate_option, run_train_options, train_options

FAST_DQN = DQNConfig(lr=1e-3, epsilon_decay_steps=1500, replay_start_size=200)


class FakeRun:
    """A classifier run stand-in: member m of subgoal s says 'holds' iff the truth holds and m == 0."""

    def __init__(self, layout, domain: str = "minigrid", k: int = 3) -> None:
        self.layout, self.domain, self.method, self.k = layout, domain, "divdis", k
        self.subgoals = MINIGRID_SUBGOALS
        self.calls = 0

    def predict_all(self, frames: np.ndarray) -> dict[str, np.ndarray]:
        self.calls += 1
        raise_if = frames.shape[1:] != (3, 84, 84)
        assert not raise_if
        return {s: np.zeros((len(frames), self.k), np.float32) for s in self.subgoals} | {
            "CollectRedKey": np.tile(np.array([[0.9, 0.1, 0.4]], np.float32), (len(frames), 1))}


def test_predicate_termination_matches_truth() -> None:
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    env.reset()
    term = PredicateTermination("CollectRedKey", env.layout)
    assert not term.holds(env.get_state())
    env.step(3)  # the red key lies right in front of the agent in this task
    assert term.holds(env.get_state())
    assert term.holds(env.get_state()) == predicate_table(env.get_state()[None], env.layout)["CollectRedKey"][0]


def test_classifier_termination_member_threshold_and_memo() -> None:
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    env.reset()
    run = FakeRun(env.layout)
    terms = classifier_terminations(run, GridFrames(env.renderer))
    assert [t.name for t in terms][:3] == ["CollectBlueKey/m0", "CollectBlueKey/m1", "CollectBlueKey/m2"]
    assert len(terms) == 15
    red = [t for t in terms if t.subgoal == "CollectRedKey"]
    state = env.get_state()
    assert [t.holds(state) for t in red] == [True, False, False]
    assert run.calls == 1  # one forward pass per distinct state, shared by all members


class VaryingRun(FakeRun):
    """Probabilities that change from frame to frame, so members disagree across states."""

    def predict_all(self, frames: np.ndarray) -> dict[str, np.ndarray]:
        self.calls += 1
        level = frames.reshape(len(frames), -1).astype(np.float64).mean(axis=1, keepdims=True)
        return {s: (np.sin(level * (i + 1) + np.arange(self.k)) + 1) / 2 for i, s in enumerate(self.subgoals)}


def test_all_hold_answers_as_each_termination() -> None:
    """`OptionSet.fires` answers for all options at once exactly what each termination says."""
    from hypcli.options.termination import AllHold, ClassifierTermination

    env = DoorMultiKeyEnv(task_seed=3)
    env.reset()
    frames = GridFrames(env.renderer)
    members = classifier_terminations(VaryingRun(env.layout), frames)
    members.append(ClassifierTermination(members[0].cache, "GoToGoal", 1, threshold=0.2))
    truth = [PredicateTermination(s, env.layout) for s in MINIGRID_SUBGOALS for _ in range(2)]
    rng = np.random.default_rng(0)
    states = []
    for _ in range(300):
        env.step(int(rng.integers(6)))
        states.append(env.get_state())
    for terms in (members, truth, members[:4] + truth[:3]):
        every = AllHold(terms)
        answers = np.stack([every(s) for s in states])
        assert answers.dtype == bool and answers.shape == (len(states), len(terms))
        assert np.array_equal(answers, [[t.holds(s) for t in terms] for s in states])
        assert 0 < answers.mean() < 1


def test_bad_classifier_run_is_refused() -> None:
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    with pytest.raises(HypError, match="domain 'montezuma'"):
        classifier_terminations(FakeRun(env.layout, domain="montezuma"), GridFrames(env.renderer))
    with pytest.raises(HypError, match="no subgoal 'Fly'"):
        classifier_terminations(FakeRun(env.layout), GridFrames(env.renderer), subgoals=("Fly",))
    with pytest.raises(HypError, match="unknown subgoal"):
        PredicateTermination("Fly", env.layout)


@pytest.mark.parametrize("learning", ["separate", "intra"])
def test_option_learns_collect_red_key(learning: str) -> None:
    """A perfect-hypothesis option learns CollectRedKey on a fixed 8x8 layout in 3000 steps."""
    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=0)
    env.reset()
    options = OptionSet([PredicateTermination("CollectRedKey", env.layout)], FAST_DQN, 7, GridFrames(env.renderer), 20,
                        learning)
    train_options(options, env, 3000, chain_starts=0.5, rng=np.random.default_rng(0))
    ev = evaluate_option(options.options[0], env, 100, 0.05, np.random.default_rng(0))
    assert ev["fired"].mean() >= 0.8
    assert (ev["truth"] == ev["fired"]).all()  # a perfect hypothesis fires exactly on the truth
    assert ev["steps"][ev["fired"]].mean() < 6  # the key is 3 actions away
    # lean replay: compact int16 states, not frames, and well under 1 KB per transition
    learner = options.learner
    replay = learner.agents[0].replay_buffer if learning == "separate" else learner.replay
    item = replay.memory.data[0][0]
    assert item["state"].dtype == np.int16 and item["state"].shape == (STATE_SIZE,)
    assert len(pickle.dumps(list(replay.memory.data))) / len(replay) < 1024


def test_chained_starts_begin_where_other_subgoals_fired() -> None:
    """OpenRedDoor's executions start where CollectRedKey fired, holding the red key, and never
    where a hypothesis of its own subgoal did; without chaining all start at the start state."""
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    env.reset()
    for fraction in (0.5, 0.0):
        import_pfrl().utils.set_random_seed(0)
        options = make_options([PredicateTermination(s, env.layout) for s in ("CollectRedKey", "OpenRedDoor")],
                               DQNConfig(replay_start_size=100_000), env.renderer, 10)  # no updates: fast
        starts: list[np.ndarray] = []
        door = options.options[1]
        original = door.execute
        door.execute = lambda e, state, **kw: starts.append(state.copy()) or original(e, state, **kw)
        train_options(options, env, 1000, chain_starts=fraction, rng=np.random.default_rng(0))
        at_start = np.array([(s == env.layout.start_state()).all() for s in starts])
        holding_red = np.array([s[3] == 0 for s in starts])
        if fraction:
            assert 0.3 < (~at_start).mean() < 0.7 and (holding_red == ~at_start).all()
        else:
            assert at_start.all()


def test_train_options_outputs_and_reload(tmp_path: Path) -> None:
    config = TrainOptionsConfig(out=tmp_path / "opts", task_seed=3, grid_size=6, steps=300, timeout=10,
                                eval_episodes=7, subgoals=("CollectRedKey", "GoToGoal"),
                                dqn=DQNConfig(replay_start_size=50, epsilon_decay_steps=200))
    out = run_train_options(config, show_progress=False)
    run = json.loads((out / "run.json").read_text())
    assert run["method"] == "perfect" and run["seed"] == 0 and "git_commit" in run["provenance"]
    assert [row["option"] for row in run["summary"]] == ["CollectRedKey/perfect", "GoToGoal/perfect"]
    ev = np.load(out / "evaluations.npz")
    assert len(ev["option"]) == 14 and set(ev) >= {"x", "y", "fired", "truth", "steps"}
    assert (ev["steps"] <= 10).all()
    assert (out / "summary.csv").read_text().startswith("option,fired,truth")
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    terms = [PredicateTermination(s, env.layout) for s in ("CollectRedKey", "GoToGoal")]
    fresh = make_options(terms, DQNConfig(), env.renderer, 10)
    assert fresh.load(out / "options") == 600  # the env steps the training took
    assert fresh.learner.option_steps.tolist() == [300, 300]  # exploration resumes where it left off
    assert len(fresh.learner.replay) == 600  # and so does the shared replay
    with pytest.raises(HypError, match="do not match"):
        make_options(terms[::-1], DQNConfig(), env.renderer, 10).load(out / "options")
    with pytest.raises(HypError, match="learned with 'intra', not 'separate'"):
        make_options(terms, DQNConfig(), env.renderer, 10, "separate").load(out / "options")
    with pytest.raises(HypError, match="exists"):
        run_train_options(config, show_progress=False)
    with pytest.raises(HypError, match="unknown subgoal"):
        run_train_options(TrainOptionsConfig(out=tmp_path / "bad", subgoals=("Fly",)), show_progress=False)


def test_target_interval_must_be_multiple_of_update_interval() -> None:
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    for learning in ("intra", "separate"):
        with pytest.raises(HypError, match="multiple of the update interval 4"):
            OptionSet([PredicateTermination("GoToGoal", env.layout)], DQNConfig(target_update_interval=10), 7,
                      GridFrames(env.renderer), 10, learning)


def test_lazy_greedy_dqn_matches_stock_pfrl() -> None:
    """Skipping the forward pass on random actions changes nothing: same actions, same weights."""
    import torch

    from hypcli.options.dqn import make_dqn

    pfrl = import_pfrl()
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    runs = []
    for lazy in (True, False):
        pfrl.utils.set_random_seed(0)
        agent = make_dqn(DQNConfig(replay_start_size=50, epsilon_decay_steps=400), 7, GridFrames(env.renderer))
        if not lazy:
            agent.__class__ = pfrl.agents.DQN
        env.reset(seed=3)
        actions = []
        for _ in range(600):
            action = agent.act(env.get_state())
            _, reward, terminated, truncated, _ = env.step(action)
            agent.observe(env.get_state(), reward, terminated, truncated)
            actions.append(action)
            if terminated or truncated:
                env.reset()
        runs.append((actions, torch.cat([p.flatten() for p in agent.model.parameters()])))
    assert type(make_dqn(DQNConfig(), 7, GridFrames(env.renderer))).__name__ == "LazyGreedyDQN"
    assert runs[0][0] == runs[1][0]
    assert torch.equal(runs[0][1], runs[1][1])
