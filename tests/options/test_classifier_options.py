"""Integration: options whose hypotheses are members of a real (tiny) classifier run."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hypcli.options import DQNConfig
from hypcli.options.train import TrainOptionsConfig, run_train_options


def test_train_options_on_a_classifier_run(tmp_path: Path, minigrid_labeled: Path, monkeypatch,
                                           capsys) -> None:
    from cli_in_process import hyp

    run_dir = tmp_path / "cls"
    code, _, stderr = hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                          "--method", "standard", "--members", "2", "--subgoal", "CollectRedKey,GoToGoal",
                          "--epochs", "1", "--arch", "small", "--threads", "1", "--out", run_dir, "--quiet")
    assert code == 0, stderr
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
