"""Figures 5 and 6 from agent runs: files, numbers and the choice of hypotheses shown."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from hypcli.agent import AgentConfig, run_agent
from hypcli.errors import HypError
from hypcli.experiments.reporting.plots import figure6, find_agent_runs, make_figures, reward_curve
from hypcli.options import DQNConfig


def test_reward_curve_window_and_carry() -> None:
    episodes = [[10, 1.0], [20, 0.0], [90, 0.2]]
    curve = reward_curve(episodes, np.array([5.0, 20.0, 50.0, 100.0]), window=30)
    assert curve.tolist() == [0.0, 0.5, 0.5, 0.2]


def test_figures_from_runs(tmp_path: Path) -> None:
    for method, seed in (("perfect", 0), ("perfect", 1), ("flat-ppo", 0)):
        run_agent(AgentConfig(method=method, out=tmp_path / "runs" / f"{method}-s{seed}", task_seed=3,
                              grid_size=6, steps=250, seed=seed, timeout=10, max_episode_steps=40,
                              dqn=DQNConfig(replay_start_size=100)), show_progress=False)
    paths, table = make_figures(tmp_path / "runs", tmp_path / "fig", method="perfect")
    assert [p.name for p in paths] == ["figure5.png", "figure6.png", "choices.png"]  # choices: the perfect runs' options
    assert all(p.stat().st_size > 10_000 for p in paths)
    assert [row["method"] for row in table] == ["perfect", "flat-ppo"]
    assert table[0]["runs"] == 2 and table[0]["tasks"] == [3]
    saved = json.loads((tmp_path / "fig" / "figure5.json").read_text())
    assert saved["methods"] == table
    choices = json.loads((tmp_path / "fig" / "choices.json").read_text())["runs"]
    assert [row["label"] for row in choices] == ["perfect", "perfect"]
    shutil.copytree(tmp_path / "runs" / "perfect-s1", tmp_path / "runs" / "perfect-s1-copy")  # as --reuse copies a cell
    runs = find_agent_runs(tmp_path / "runs")
    assert [Path(r["folder"]).name for r in runs] == ["flat-ppo-s0", "perfect-s0", "perfect-s1"]  # the copy counts once
    unfinished = tmp_path / "runs" / "flat-ppo-s0" / "run.json"
    record = json.loads(unfinished.read_text())
    unfinished.write_text(json.dumps({**record, "status": "training"}))  # as a killed run leaves it
    assert [r["method"] for r in find_agent_runs(tmp_path / "runs")] == ["perfect", "perfect"]
    with pytest.raises(HypError, match="unknown subgoal 'Fly'"):
        figure6(runs, tmp_path / "fig", subgoal="Fly", method="perfect")
    for bad in ({"subgoal": "Fly"}, {"method": "foo"}, {"method": "divdis"}):
        with pytest.raises(HypError):
            make_figures(tmp_path / "runs", tmp_path / "refused", **bad)
        assert not (tmp_path / "refused").exists(), "refused before anything is written"
    with pytest.raises(HypError, match="no run of method divdis"):
        figure6(runs, tmp_path / "fig", method="divdis")
