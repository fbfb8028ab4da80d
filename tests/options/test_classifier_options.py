"""Integration: options whose hypotheses are members of a real (tiny) classifier run."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

from hypcli.options import DQNConfig
from hypcli.options.train import TrainOptionsConfig, run_train_options


def test_train_options_on_a_classifier_run(tmp_path: Path, minigrid_labeled: Path) -> None:
    run_dir = tmp_path / "cls"
    result = subprocess.run(
        [sys.executable, "-m", "hypcli", "train-classifiers", "--labeled", str(minigrid_labeled),
         "--method", "standard", "--members", "2", "--subgoal", "CollectRedKey,GoToGoal",
         "--epochs", "1", "--arch", "small", "--threads", "1", "--out", str(run_dir), "--quiet"],
        capture_output=True, text=True, timeout=300, env={**os.environ, "COLUMNS": "200"})
    assert result.returncode == 0, result.stderr
    out = run_train_options(TrainOptionsConfig(out=tmp_path / "opts", classifiers=run_dir, task_seed=3,
                                               steps=150, timeout=10, eval_episodes=4,
                                               dqn=DQNConfig(replay_start_size=50)), show_progress=False)
    run = json.loads((out / "run.json").read_text())
    assert run["method"] == "standard"
    assert [r["option"] for r in run["summary"]] == ["CollectRedKey/m0", "CollectRedKey/m1",
                                                     "GoToGoal/m0", "GoToGoal/m1"]
    ev = np.load(out / "evaluations.npz")
    assert len(ev["option"]) == 16
    # an option stops early only when its member fired (or the task ended)
    assert (ev["fired"] | (ev["steps"] == 10) | ev["truth"]).all()
