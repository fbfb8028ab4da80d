"""Agent checkpoints as plain data: a loaded agent goes on as the original, unknown versions are refused."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from hypcli.agent import AgentConfig, run_agent
from hypcli.agent.hierarchical import (CHECKPOINT, OLD_CHECKPOINT, HierarchicalAgent, load_checkpoint, make_env,
                                       save_checkpoint)
from hypcli.errors import HypError
from hypcli.options import DQNConfig
from hypcli.options.checkpoint import VERSION
from hypcli.options.pfrl_util import import_pfrl

TINY_DQN = DQNConfig(replay_start_size=100, epsilon_decay_steps=500)


def tiny(method: str, out: Path, steps: int, **kw) -> AgentConfig:
    return AgentConfig(method=method, out=out, task_seed=3, grid_size=6, steps=steps, seed=0,
                       timeout=10, max_episode_steps=50, dqn=TINY_DQN, **kw)


def parameters(agent: HierarchicalAgent) -> list[torch.Tensor]:
    """The controller's and the options' weights."""
    modules = [agent.controller.model]
    if agent.options is not None:
        learner = agent.options.learner
        modules += [a.model for a in learner.agents] if hasattr(learner, "agents") else [learner.model]
    return [p.detach().clone() for m in modules for p in m.parameters()]


@pytest.mark.parametrize("method, extra", [
    ("perfect", {}),                                            # PPO over intra-option DQNs
    ("flat-dqn", {}),                                           # DQN over actions, frontier explorer
    ("planted", {"selection": "bandit", "learning": "separate", "planted_k": 2,
                 "bandit_discount": 0.9}),  # bandit (credit discounted), one DQN each
], ids=["perfect", "flat-dqn", "planted-bandit"])
def test_a_loaded_agent_goes_on_as_the_original(method: str, extra: dict, tmp_path: Path) -> None:
    """Saved mid-episode (as on Ctrl-C), past its first updates, and loaded into a freshly built
    agent: the next decisions, option steps and updates are the original's, so both write the
    same records and end with the same weights."""
    config = tiny(method, tmp_path, steps=1200, **extra)
    import_pfrl().utils.set_random_seed(config.seed)
    original = HierarchicalAgent(config, make_env(config))
    saved_at = 517
    original.train(saved_at, show_progress=False)
    while original.state is None:  # until mid-episode
        saved_at += 1
        original.train(saved_at, show_progress=False)
    save_checkpoint(original, tmp_path)
    assert zipfile.is_zipfile(tmp_path / "checkpoint" / CHECKPOINT)
    original.train(1200, show_progress=False)

    loaded = load_checkpoint(tmp_path)
    assert loaded is not original and loaded.step == saved_at and loaded.state is not None and len(loaded.records.episodes) > 0
    loaded.train(1200, show_progress=False)
    assert loaded.records.to_json() == original.records.to_json()
    assert loaded.records.terminations == original.records.terminations
    assert loaded.env.visits == original.env.visits
    assert all(torch.equal(a, b) for a, b in zip(parameters(loaded), parameters(original)))
    if method == "planted":
        assert np.array_equal(loaded.bandit.successes + loaded.bandit.failures,
                              original.bandit.successes + original.bandit.failures)


def with_version(path: Path, version: object) -> None:
    """Rewrite the format version that an archive's data.json names."""
    with zipfile.ZipFile(path) as z:
        entries = {name: z.read(name) for name in z.namelist()}
    data = json.loads(entries["data.json"])
    entries["data.json"] = json.dumps({**data, "version": version}).encode()
    with zipfile.ZipFile(path, "w") as z:
        for name, content in entries.items():
            z.writestr(name, content)


def hyp(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hypcli", *args], capture_output=True, text=True,
                          timeout=300, env={**os.environ, "COLUMNS": "200"})


def test_a_checkpoint_of_an_unknown_format_version_is_refused_in_one_line(tmp_path: Path) -> None:
    config = AgentConfig(method="perfect", out=tmp_path / "run", steps=120, timeout=10, max_episode_steps=40,
                         dqn=DQNConfig(replay_start_size=50))
    out = run_agent(config, show_progress=False)
    with_version(out / "checkpoint" / CHECKPOINT, VERSION + 1)
    result = hyp("run-agent", "--method", "perfect", "--steps", "600", "--timeout", "10", "--max-episode-steps",
                 "40", "--replay-start-size", "50", "--out", str(out), "--resume", "--quiet")
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2 and len(lines) == 1, result.stderr
    assert f"checkpoint format version {VERSION + 1} is not the version {VERSION}" in lines[0]

    (out / "checkpoint" / CHECKPOINT).rename(out / "checkpoint" / OLD_CHECKPOINT)  # a pickle of before
    with pytest.raises(HypError, match="older hypcli"):
        run_agent(replace(config, steps=600, resume=True), show_progress=False)


def test_an_options_snapshot_of_an_unknown_format_version_is_refused(tmp_path: Path) -> None:
    from hypcli.options.doormultikey import load_terminations, make_options
    from hypcli.options.option import SNAPSHOT

    env = make_env(tiny("perfect", tmp_path, steps=100))
    terms, _ = load_terminations(None, env.renderer)
    make_options(terms, TINY_DQN, env.renderer, 10).save(tmp_path / "options", env_steps=0)
    with_version(tmp_path / "options" / SNAPSHOT, "0.9")
    with pytest.raises(HypError, match="format version '0.9' is not the version") as refused:
        make_options(terms, TINY_DQN, env.renderer, 10).load(tmp_path / "options")
    assert "\n" not in str(refused.value)
