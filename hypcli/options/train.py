"""`hyp train-options`: train one option per hypothesis of a classifier run in one task.

Each option learns on its own pseudo-reward for `steps` env steps, then is evaluated over
`eval_episodes` executions from the start state, recording where it stopped, whether the
ground-truth predicate of its subgoal held there and how many steps it took.

Options train round-robin. An execution begins at the task's start state or, with
probability `chain_starts`, at a state where an option of another subgoal has fired: the
states a hierarchical agent calls it from (OpenRedDoor right after a key was collected).
From the start state alone, an option whose subgoal needs another one first (OpenRedDoor
needs the red key) almost never sees its reward.
"""

from __future__ import annotations

from collections import deque
from pathlib import Path
from typing import Any

import numpy as np

from hypcli.atomic import atomic_path, write_csv
from hypcli.envs.doormultikey import DoorMultiKeyEnv
from hypcli.envs.predicates import predicate_table
from hypcli.options.config import TrainOptionsConfig
from hypcli.options.doormultikey import load_terminations, make_options
from hypcli.options.option import Option, OptionSet
from hypcli.options.pfrl_util import import_pfrl
from hypcli.progress import OnProgress, bar_progress, progress_bar
from hypcli.provenance import jsonable
from hypcli.runfolder import RunFolder


ROUND_STEPS = 1000
"""Env steps each option trains per round-robin round."""

FIRED_MEMORY = 200
"""Recent states where an option fired, kept as chained starts for the other subgoals."""


def train_options(options: OptionSet, env: DoorMultiKeyEnv, steps: int, chain_starts: float,
                  rng: np.random.Generator, progress: OnProgress | None = None) -> None:
    """Train every option for `steps` env steps, round-robin, with chained starts (see module doc).

    `progress` is told the env steps of each finished round.
    """
    fired: list[deque[np.ndarray]] = [deque(maxlen=FIRED_MEMORY) for _ in options.options]
    done = [0] * len(options)
    while min(done) < steps:
        for k, option in enumerate(options.options):
            starts = [s for j, f in enumerate(fired)
                      if options.options[j].termination.subgoal != option.termination.subgoal for s in f]

            def start(env: DoorMultiKeyEnv) -> np.ndarray:
                env.reset()
                if starts and rng.random() < chain_starts:
                    env.set_state(starts[int(rng.integers(len(starts)))])
                return env.get_state()

            runs = option.learn(env, min(steps, done[k] + ROUND_STEPS) - done[k], start)
            fired[k].extend(ex.state for ex in runs if ex.fired and not ex.task_terminated)
            done[k] += sum(ex.steps for ex in runs)
            if progress is not None:
                progress(sum(ex.steps for ex in runs))


def evaluate_option(option: Option, env: DoorMultiKeyEnv, episodes: int, epsilon: float,
                    rng: np.random.Generator) -> dict[str, np.ndarray]:
    """`episodes` epsilon-greedy executions from the start state: where each stopped, whether
    the hypothesis fired and the truth held there, and its steps."""
    rows = []
    for ex in option.evaluate(env, episodes, epsilon, rng):
        truth = bool(predicate_table(ex.state[None], env.layout)[option.termination.subgoal][0])
        rows.append((ex.state[0], ex.state[1], ex.state[2], ex.fired, truth, ex.steps))
    arr = np.array(rows, dtype=np.int64).reshape(-1, 6)
    return {"x": arr[:, 0], "y": arr[:, 1], "dir": arr[:, 2], "fired": arr[:, 3].astype(bool),
            "truth": arr[:, 4].astype(bool), "steps": arr[:, 5]}


def summarize(names: list[str], evals: list[dict[str, np.ndarray]]) -> list[dict[str, Any]]:
    """Per option: how often the hypothesis fired, how often the truth held, mean steps."""
    table = []
    for name, ev in zip(names, evals):
        fired = ev["fired"]
        table.append({"option": name, "fired": float(fired.mean()), "truth": float(ev["truth"].mean()),
                      "truth_when_fired": float(ev["truth"][fired].mean()) if fired.any() else float("nan"),
                      "mean_steps": float(ev["steps"].mean())})
    return table


FORMAT, VERSION = "hypcli.options.train", 1
WHAT = "`hyp train-options` output"


def run_train_options(config: TrainOptionsConfig, show_progress: bool = True) -> Path:
    """Train, evaluate and save every option of a classifier run in task `task_seed`.

    The run is built under a temporary name and renamed into place when complete.
    """
    with RunFolder.new(config.out, FORMAT, VERSION, WHAT, jsonable(config), force=config.force,
                       staged=True) as run:
        pfrl = import_pfrl()
        pfrl.utils.set_random_seed(config.seed)
        env = DoorMultiKeyEnv(task_seed=config.task_seed, size=config.grid_size)
        env.reset(seed=config.task_seed)
        terminations, method = load_terminations(config.classifiers, env.renderer, config.subgoals)
        options = make_options(terminations, config.dqn, env.renderer, config.timeout, config.learning)
        rng = np.random.default_rng(config.seed)
        with progress_bar(show_progress) as bar:
            task = bar.add_task(f"train {len(options)} options", total=len(options) * config.steps)
            train_options(options, env, config.steps, config.chain_starts, rng, bar_progress(bar, task))
            bar.update(task, info="evaluating")
            evals = [evaluate_option(o, env, config.eval_episodes, config.eval_epsilon, rng)
                     for o in options.options]
        table = summarize([o.name for o in options.options], evals)
        options.save(run.path / "options", env_steps=len(options) * config.steps)
        with atomic_path(run.path / "evaluations.npz") as tmp, open(tmp, "wb") as fh:
            np.savez(fh, option=np.repeat(np.arange(len(options)), config.eval_episodes),
                     **{k: np.concatenate([e[k] for e in evals]) for k in evals[0]})
        write_csv(run.path / "summary.csv", tuple(table[0]), table)
        run.complete(stage="train-options", method=method, seed=config.seed, summary=table)
    return Path(config.out)
