"""The paper's policy experiment on Montezuma's Revenge (Algorithm 3, Figures 3 and 4).

For every cell of a finished `hyp montezuma-classifier` run (a method among cnn, standard,
divdis and D-BAT, a seed, the first n rooms of its room order; the cell records the weights its
classifier was trained at), the best member of that cell's classifier becomes a termination
signal: a pfrl DQN option is trained from each ladder top, rewarded 1 (and terminated) only
when the member's probability exceeds 0.5 on the current 4x84x84 stack. Losing a life also
ends an episode (terminal, reward 0); an episode longer than `max_episode_steps` is cut.
The trained option is then executed `executions` times from the same ladder top, each
execution scored by where it stopped: the Manhattan distance to the nearest true base of the
ladder's target room (`hypcli.envs.ladders.termination_distance`; a stop in a neighbouring
room is routed through the exit, a stop in any other room is unscored, distance inf).

The option is the shared option core's (`hypcli.options.ladder`): pfrl's DQN with the
lazy-greedy speed-up, `PrioritizedReplayBuffer` and `LinearDecayEpsilonGreedy`, on the
memory-lean frame replay (`hypcli.options.frame_replay`); hyperparameters are the Montezuma
preset of `DQNConfig` (epsilon 1 -> 0.01 over 4e5 steps at paper scale). The ALE is
deterministic (sticky actions 0), so executions act epsilon-greedily with EVAL_EPSILON = 0.05
(a common Atari evaluation epsilon; the greedy policy would repeat one trajectory 100 times).
A distance is scored for the option's own terminations only (the member fired); an execution
cut by the step limit or ended by a lost life counts in the termination rate (`fired_fraction`)
instead, as the authors count a run without a termination apart (they give it distance 300).

Choices the paper leaves open or that differ from it: episodes are capped at 100 steps (paper
scale; a climb down takes 9-59 steps holding DOWN); a lost life ends an episode; the mean
distance of a cell averages the finite distances of its terminations and counts the unscored
(inf) ones apart (they are stored as JSON `Infinity`); pfrl requires the target-update interval (the paper's
10) to be a multiple of the update interval 4, so DQNConfig's 8 is used.

Each option is one cell (`run_cell`, the sweep's `montezuma-policy` stage): its folder's
run.json holds the option's training summary and every execution ("result"). The command
`hyp montezuma-policy` runs one cell per finished classifier cell and ladder top:

    run.json               format marker, schema version, status, config (the settings), provenance
    cells/<cell>/          one option cell (run.json), and the sweep's markers in .sweep/
    terminations.csv       one row per execution of every finished cell
    results.csv            one row per cell (method, seed, rooms, ladder): mean distance etc.
    figure3.png            mean termination distance against the number of training rooms
    figure4.png            termination positions of one ladder's options, whose base room was
                           never trained on, on the images of its rooms
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hypcli.atomic import write_csv
from hypcli.classifiers.run import read_config
from hypcli.envs.ladders import LADDERS, mean_termination_distance, termination_distance
from hypcli.envs.montezuma import MontezumaSim
from hypcli.errors import HypError
from hypcli.experiments.stages.montezuma.classifier import (CELL_FORMAT, CELL_VERSION, CELL_WHAT,
                                                            read_experiment, setting)
from hypcli.experiments.stages.montezuma.config import (EXPERIMENT_METHODS, MontezumaPolicyConfig,
                                                        PolicyScale)
from hypcli.options.ladder import dqn_updates, ladder_option
from hypcli.options.option import Execution, Option
from hypcli.options.pfrl_util import import_pfrl
from hypcli.provenance import jsonable
from hypcli.runfolder import RunFolder

EXPERIMENT_FORMAT = "hypcli.experiments.montezuma_policy"
EXPERIMENT_VERSION = 3
WHAT = "Montezuma policy experiment (`hyp montezuma-policy`)"
OPTION_FORMAT = "hypcli.experiments.montezuma_policy.cell"
OPTION_VERSION = 1
OPTION_WHAT = "Montezuma option cell"
METHODS = EXPERIMENT_METHODS
"""Every method the classifier experiment trains: cnn, standard, divdis and D-BAT."""
THRESHOLD = 0.5
EVAL_EPSILON = 0.05


# -- the grid: an option from each ladder top per finished classifier cell -------------------

def check_scale(config: MontezumaPolicyConfig) -> PolicyScale:
    """The config's scale with its overrides and its ladders filled in, checked again (a field
    may have been set since the config was made); bad values raise a one-line HypError."""
    config.validate()
    return replace(config.resolved_scale(), ladders=config.scale_ladders())


def check_config(config: MontezumaPolicyConfig) -> tuple[MontezumaPolicyConfig, list[dict[str, Any]]]:
    """Validate the config against the classifier experiment; returns the config with its
    methods, seeds, room counts and ladders filled in, and the classifier cells it uses. Every
    classifier is loaded here, so a damaged one is refused before anything is written."""
    from hypcli.classifiers import load_classifier_run

    scale = check_scale(config)
    rows = read_experiment(config.classifiers)
    have = {(r["method"], r["seed"], r["n_rooms"]): r for r in rows}
    methods = config.methods or tuple(m for m in METHODS if any(k[0] == m for k in have))
    seeds = config.seeds if config.seeds is not None else \
        scale.seeds if scale.seeds is not None else tuple(sorted({k[1] for k in have}))
    counts = scale.room_counts or tuple(sorted({k[2] for k in have}))
    used = []
    for n in counts:
        for seed in seeds:
            for method in methods:
                if (method, seed, n) not in have:
                    raise HypError(f"{config.classifiers} has no finished cell for {method}, seed "
                                   f"{seed}, {n} room(s); run `hyp montezuma-classifier` for it first")
                used.append(have[(method, seed, n)])
    for row in used:
        path = Path(row["folder"]) / row["classifier_run"]
        if load_classifier_run(path).domain != "montezuma":
            raise HypError(f"{path}: a classifier run for domain {load_classifier_run(path).domain}, "
                           f"the options need montezuma (ClimbDownLadder)")
    config = replace(config, methods=tuple(methods), seeds=tuple(seeds),
                     room_counts=tuple(counts), ladders=scale.ladders)
    return config, used


def grid_stages(config: MontezumaPolicyConfig, used: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The command's grid as one sweep stage (a spec entry): an option cell per classifier
    cell in `used` and ladder."""
    fixed = {k: v for k, v in jsonable(config).items() if k in ("scale", "steps", "executions",
                                                                "max_episode_steps")}
    folders = {Path(r["folder"]).parent for r in used}
    assert len(folders) == 1, "the cells of one classifier experiment lie in one folder"
    return [{"name": "cells", "type": "montezuma-policy", "over": ["classifier", "ladder"],
             "axes": {"classifier": [Path(r["folder"]).name for r in used],
                      "ladder": list(config.ladders or ())},
             "key": "{classifier}-L{ladder}",
             "params": {**fixed, "classifier": f"{folders.pop()}/{{classifier}}", "ladder": "{ladder}"}}]


def figure4_ladder(rows: list[dict[str, Any]], chosen: int | None = None) -> int:
    """The ladder of Figure 4 among the option cells `rows`: `chosen`, else the last one whose
    base room no cell trained on (the demo: 14 -> 22), else the last ladder."""
    if chosen is not None:
        return int(chosen)
    ladders = sorted({c["ladder"] for c in rows})
    trained = {r for c in rows for r in c["rooms"]}
    unseen = [i for i in ladders if LADDERS[i].base_room not in trained]
    return (unseen or ladders)[-1]


GRID_KEYS = ("seeds", "room_counts", "ladders")


def settings(config: MontezumaPolicyConfig) -> dict[str, Any]:
    """What decides every cell's result; a run folder serves one set of settings (seeds, room
    counts and ladders may grow between invocations: they only pick cells)."""
    return {"scale": config.scale, **asdict(config.resolved_scale()),
            "seeds": list(config.seeds or ()), "room_counts": list(config.room_counts or ()),
            "ladders": list(config.ladders or ()),
            "dqn": asdict(config.dqn()), "threshold": THRESHOLD, "eval_epsilon": EVAL_EPSILON,
            "classifiers": str(Path(config.classifiers).resolve())}


# -- one cell: train an option, execute it, score where it stopped ---------------------------

def train_summary(option: Option, runs: list[Execution], seconds: float) -> dict[str, Any]:
    """What the learning executions did."""
    done = sum(r.steps for r in runs)
    return {"train_steps": done, "train_episodes": len(runs), "train_fired": sum(r.fired for r in runs),
            "train_died": sum(r.task_terminated for r in runs), "dqn_updates": dqn_updates(option),
            "train_seconds": round(seconds, 3),
            "train_steps_per_second": round(done / seconds, 1) if seconds else math.nan}


def scored(runs: list[Execution], target_room: int) -> list[dict[str, Any]]:
    """Each execution with where it stopped and its termination distance to `target_room`."""
    rows = []
    for i, run in enumerate(runs):
        room, x, y = run.info["room"], run.info["x"], run.info["y"]
        term = termination_distance(room, x, y, target_room)
        rows.append({"execution": i, "steps": run.steps, "fired": run.fired, "died": run.task_terminated,
                     "room": room, "x": x, "y": y, "target_room": term.target_room,
                     "in_target_room": term.in_target_room, "distance": term.distance})
    return rows


def run_cell(config: MontezumaPolicyConfig, folder: Path) -> Path:
    """Train the option of one classifier cell's best member from one ladder top and execute
    it; the cell's run.json holds the record ("result"). Built under a temporary name, so a
    killed cell leaves nothing."""
    scale, dqn = check_scale(config), config.dqn()
    [ladder] = scale.ladders
    spec = LADDERS[ladder]
    source = RunFolder(config.classifiers, CELL_FORMAT, CELL_VERSION, CELL_WHAT).read()
    if source.get("status") != "complete":
        raise HypError(f"{config.classifiers}: the classifier cell is not complete")
    row = source["result"]
    shared = {k: v for k, v in settings(config).items() if k not in (*GRID_KEYS, "classifiers")}
    classifier_run = Path(config.classifiers) / row["classifier_run"]
    trained = setting(row["method"], read_config(classifier_run).to_dict())
    seed = 1000 * row["seed"] + ladder  # the classifier seed and the ladder together, so cells differ
    with RunFolder.new(folder, OPTION_FORMAT, OPTION_VERSION, OPTION_WHAT,
                       jsonable({**shared, "classifier": config.classifiers, "ladder": ladder}),
                       staged=True) as cell:
        import_pfrl().utils.set_random_seed(seed)
        sim = MontezumaSim()
        try:
            option, env = ladder_option(sim, spec, classifier_run, row["best_member"], dqn,
                                        scale.arch, scale.max_episode_steps)
            start = time.perf_counter()
            runs = option.learn(env, scale.steps, whole_episodes=True)
            summary = train_summary(option, runs, time.perf_counter() - start)
            rows = scored(option.evaluate(env, scale.executions, EVAL_EPSILON,
                                          np.random.default_rng(seed)), spec.base_room)
        finally:
            sim.close()
        distances = np.array([r["distance"] for r in rows if r["fired"]], dtype=float)
        mean = mean_termination_distance(rows)
        cell.complete(result={
            "key": Path(folder).name, "method": row["method"], "seed": row["seed"],
            "n_rooms": row["n_rooms"], "rooms": list(row["rooms"]), "ladder": ladder,
            "top_room": spec.top_room, "top": list(spec.top), "target_room": spec.base_room,
            "target_seen": spec.base_room in row["rooms"], "member": row["best_member"],
            "setting": trained["setting"], "diversity_weight": trained["diversity_weight"],
            "marginal_weight": trained["marginal_weight"],
            "classifier_run": str(classifier_run), **summary,
            "executions": rows, "mean_distance": mean if math.isfinite(mean) else math.inf,
            "unscored": int(np.sum(~np.isfinite(distances))),
            "fired_fraction": float(np.mean([r["fired"] for r in rows])),
            "died_fraction": float(np.mean([r["died"] for r in rows])),
            "in_target_fraction": float(np.mean([r["in_target_room"] for r in rows])),
            "torch_threads": torch.get_num_threads(), "settings": shared})
    return Path(folder)


# -- results --------------------------------------------------------------------------------

CELL_COLUMNS = ("method", "setting", "seed", "n_rooms", "rooms", "ladder", "top_room", "target_room",
                "target_seen", "member", "mean_distance", "unscored", "fired_fraction",
                "died_fraction", "in_target_fraction", "train_steps", "train_episodes",
                "train_fired", "train_seconds", "train_steps_per_second", "classifier_run")
TERMINATION_COLUMNS = ("method", "seed", "n_rooms", "ladder", "target_room", "execution", "steps",
                       "fired", "died", "room", "x", "y", "in_target_room", "distance")


def seed_distance(rows: list[dict[str, Any]], method: str, seed: int, n_rooms: int) -> float:
    """One seed's Figure 3 point: the mean distance of its options' own terminations (executions
    that stopped because the member fired, in a scored room) over its ladders; nan when none
    fired. Executions cut by the step limit or a lost life are not terminations: the option
    never said "here", so where the player happened to be is not the member's answer."""
    return mean_termination_distance([e for r in rows if r["method"] == method and r["seed"] == seed
                                      and r["n_rooms"] == n_rooms for e in r["executions"]])


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per method and room count: each seed's mean termination distance (`seed_distance`),
    then mean and std over the seeds with a termination; and how often the options fired."""
    summary = []
    for method in METHODS:
        for n in sorted({r["n_rooms"] for r in rows if r["method"] == method}):
            group = [r for r in rows if r["method"] == method and r["n_rooms"] == n]
            seeds = sorted({r["seed"] for r in group})
            per_seed = np.array([seed_distance(group, method, s, n) for s in seeds])
            executions = [e for r in group for e in r["executions"]]
            fired = [e for e in executions if e["fired"]]
            summary.append({"method": method, "n_rooms": n, "seeds": len(seeds),
                            "seeds_with_terminations": int(np.isfinite(per_seed).sum()),
                            "ladders": sorted({r["ladder"] for r in group}),
                            "mean_distance_mean": float(np.nanmean(per_seed)) if np.isfinite(per_seed).any() else math.nan,
                            "mean_distance_std": float(np.nanstd(per_seed)) if np.isfinite(per_seed).any() else math.nan,
                            "executions": len(executions), "terminations": len(fired),
                            "unscored": sum(not math.isfinite(e["distance"]) for e in fired),
                            "fired_fraction": len(fired) / len(executions),
                            "in_target_fraction": float(np.mean([e["in_target_room"]
                                                                 for e in executions]))})
    return summary


def write_results(out: Path, rows: list[dict[str, Any]]) -> None:
    """terminations.csv and results.csv of the finished cells."""
    write_csv(out / "results.csv", CELL_COLUMNS, [{**r, "rooms": " ".join(map(str, r["rooms"]))} for r in rows])
    write_csv(out / "terminations.csv", TERMINATION_COLUMNS,
              [{**{k: r[k] for k in ("method", "seed", "n_rooms", "ladder", "target_room")}, **e}
               for r in rows for e in r["executions"]])
