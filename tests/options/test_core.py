"""One option core for both domains: a DoorMultiKey option and a Montezuma ladder option save,
load and resume the same way."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.ladders import LADDERS
from hypcli.envs.montezuma import MontezumaSim
from hypcli.errors import HypError
from hypcli.options import DQNConfig, PredicateTermination
from hypcli.options.doormultikey import make_options
from hypcli.options.ladder import ladder_option
from hypcli.options.pfrl_util import import_pfrl

DQN = DQNConfig(replay_size=400, replay_start_size=32, epsilon_decay_steps=120, hidden=32,
                exploration="uniform", count_over="frame")  # what both domains can do


@pytest.fixture(scope="module")
def sim():
    sim = MontezumaSim()
    yield sim
    sim.close()


@pytest.fixture(scope="module")
def ladder_classifier(tmp_path_factory: pytest.TempPathFactory, ladder_climb) -> Path:
    """A one-member ClimbDownLadder classifier run (small arch, 1 epoch) on a ladder climb."""
    from hypcli.classifiers import TrainingData, resolve_config, train_classifiers

    frames, labels = ladder_climb
    cfg = resolve_config("montezuma", method="cnn", arch="small", epochs=1, subgoals=("ClimbDownLadder",))
    folder = tmp_path_factory.mktemp("ladder") / "cnn"
    train_classifiers(cfg, TrainingData(frames, labels, ("ClimbDownLadder",)), folder, show_progress=False)
    return folder


def minigrid_option(request: pytest.FixtureRequest):
    env = DoorMultiKeyEnv(task_seed=3, size=6)
    env.reset(seed=3)
    options = make_options([PredicateTermination("CollectRedKey", env.layout)], DQN, env.renderer,
                           timeout=12, learning="separate")
    return options.options[0], env


def ladder(request: pytest.FixtureRequest):
    sim, folder = request.getfixturevalue("sim"), request.getfixturevalue("ladder_classifier")
    return ladder_option(sim, LADDERS[0], folder, 0, DQN, "small", timeout=12)


def outcomes(option, env, steps: int) -> list[tuple]:
    """What each learning execution did, then three evaluation executions."""
    runs = option.learn(env, steps) + option.evaluate(env, 3, 0.05, np.random.default_rng(0))
    return [(r.steps, r.fired, r.task_terminated, sorted(r.info.items())) for r in runs]


def weights(option) -> torch.Tensor:
    agent = option.option_set.learner.agents[option.index]
    return torch.cat([p.detach().flatten() for p in agent.model.parameters()])


def test_pose_counts_are_refused_for_montezuma(request: pytest.FixtureRequest) -> None:
    sim, folder = request.getfixturevalue("sim"), request.getfixturevalue("ladder_classifier")
    with pytest.raises(HypError, match="compact states"):
        ladder_option(sim, LADDERS[0], folder, 0, DQNConfig(), "small", timeout=12)


@pytest.mark.parametrize("build", [minigrid_option, ladder], ids=["minigrid", "montezuma"])
def test_save_load_resume_is_the_same_for_both_domains(build, request: pytest.FixtureRequest,
                                                       tmp_path: Path) -> None:
    """Saved mid-training and loaded into a fresh option, training goes on exactly as in the
    original: same executions, the same weights, step counts and replay."""
    pfrl = import_pfrl()
    pfrl.utils.set_random_seed(0)
    original, env = build(request)
    original.learn(env, 100)
    original.option_set.save(tmp_path / "snap", env_steps=100)
    pfrl.utils.set_random_seed(1)
    after_original = outcomes(original, env, 100)

    fresh, fresh_env = build(request)
    assert fresh.option_set.load(tmp_path / "snap") == 100
    agent = fresh.option_set.learner.agents[0]
    assert agent.t == 100 and agent.optim_t > 0 and len(agent.replay_buffer) == 100
    pfrl.utils.set_random_seed(1)
    assert outcomes(fresh, fresh_env, 100) == after_original
    assert torch.equal(weights(fresh), weights(original))


@pytest.mark.parametrize("build", [minigrid_option, ladder], ids=["minigrid", "montezuma"])
def test_load_refuses_other_options_for_both_domains(build, request: pytest.FixtureRequest,
                                                     tmp_path: Path) -> None:
    option, env = build(request)
    option.option_set.save(tmp_path / "snap")
    other = make_options([PredicateTermination("GoToGoal", DoorMultiKeyEnv(task_seed=3, size=6).layout)],
                         DQN, DoorMultiKeyEnv(task_seed=3, size=6).renderer, timeout=12, learning="separate")
    with pytest.raises(HypError, match="do not match"):
        other.load(tmp_path / "snap")
    with pytest.raises(HypError, match="holds no options"):
        option.option_set.load(tmp_path / "nothing")


def test_ladder_option_stops_where_its_member_fires_and_never_on_a_death(
        request: pytest.FixtureRequest) -> None:
    """The ladder option's pseudo-reward: its member's answer on the stack it reached, unless
    the player died there."""
    option, env = ladder(request)
    member = option.termination.inner
    pfrl = import_pfrl()
    pfrl.utils.set_random_seed(0)
    for run in option.learn(env, 200):
        assert not (run.fired and run.task_terminated)
        assert run.fired == member.holds(run.state) or run.task_terminated
        assert run.steps <= 12


def test_intra_option_learning_needs_rendered_states(request: pytest.FixtureRequest) -> None:
    from hypcli.options import OptionSet, StackFrames

    option, _ = ladder(request)
    with pytest.raises(HypError, match="intra-option learning needs DoorMultiKey states"):
        OptionSet([option.termination], replace(DQN), 18, StackFrames(100, "small"), 12, "intra")
