"""The paper's classifier experiment on Montezuma's Revenge (Algorithm 2, Figure 2).

Labeled rooms are added step by step, by default in the authors' `PAPER_ROOM_STEPS` (room 1;
then 2 and 6; 0, 4 and 10; ...: each step one new room with ladder bases and the rooms around
it, see hypcli.envs.ladders); `rooms` may give any other order, one room or a group per step.
After each step the methods (cnn, standard, divdis, and D-BAT on request) are retrained from
scratch on the labeled states of the rooms added so far; divdis and D-BAT also see unlabeled
states of every room not in the training set, rooms without ladders included. Each run is
then scored on a separately collected labeled set of ALL ladder rooms, including those trained
on, and the best member's accuracy and balanced accuracy are recorded per method, seed and
step. `room_counts` restricts the steps trained (a diversity study needs only 1 and 7).

Each (method, seed, step count) is one cell (`run_cell`, the sweep's `montezuma-classifier`
stage); its datasets come from `collect-montezuma` cells (`collect_config`): train (the rooms
of the order, collection seed 0), eval (every ladder room, seed 1: other placements and walks)
and unlabeled (all 24 rooms, seed 2; its labels are never read for training), collected once
and shared by every cell. A cell's folder holds its classifier run (classifier/, the `hyp
train-classifiers` layout, resume checkpoint removed once scored) and run.json, whose "result"
holds the scores: the one results format, read by `read_cells`.

`hyp montezuma-classifier` runs the grid of cells in its folder
(hypcli.experiments.stages.montezuma.commands):

    run.json                 format marker, schema version, status, config (the settings), provenance
    data/<name>/data.h5      the three datasets
    cells/<cell>/            one classifier cell; the sweep's markers say which are done (.sweep/)
    results.csv              every finished cell of the requested grid
    figure2.png              best-member accuracy against the number of training rooms
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hypcli.data.collect_montezuma import MontezumaCollectConfig
from hypcli.data.schema import SubgoalDataset, open_dataset
from hypcli.envs.ladders import LADDER_ROOMS, PAPER_ROOM_STEPS
from hypcli.envs.montezuma import NUM_ROOMS
from hypcli.errors import HypError, known
from hypcli.experiments.stages.montezuma.config import (CLASSIFIER_SCALES, EXPERIMENT_METHODS,
                                                        Collection, MontezumaClassifierConfig)
from hypcli.provenance import find_records, jsonable
from hypcli.runfolder import COMPLETE, RECORD, RunFolder

EXPERIMENT_FORMAT = "hypcli.experiments.montezuma_classifier"
EXPERIMENT_VERSION = 4
WHAT = "`hyp montezuma-classifier` run folder"
CELL_FORMAT = "hypcli.experiments.montezuma_classifier.cell"
CELL_VERSION = 1
CELL_WHAT = "Montezuma classifier cell"
SUBGOAL = "ClimbDownLadder"
UNLABELED_METHODS = ("divdis", "dbat")  # the methods that train on unlabeled states
DATASET_SEEDS = {"train": 0, "eval": 1, "unlabeled": 2, "confirm": 3}
"""The collection seed of each dataset: the eval set is other placements and walks than the
training set; confirm is a second evaluation set that no step of the experiment sees."""
THRESHOLD = 0.5  # a member says "at a ladder base" when its probability exceeds this


def check_config(config: MontezumaClassifierConfig) -> MontezumaClassifierConfig:
    """Check the config (again: a field may have been set since it was made) and put it in its
    one form: rooms one room or a group per step, room counts sorted, seeds distinct, methods
    in the experiment's order."""
    config.validate()
    steps, counts = config.room_steps(), config.counts()
    config.rooms = tuple(step[0] if len(step) == 1 else step for step in steps)
    config.room_counts = tuple(sorted(counts)) if config.room_counts else None
    config.seeds = tuple(dict.fromkeys(config.seeds))
    config.methods = tuple(m for m in EXPERIMENT_METHODS if m in config.methods)
    return config


def settings(config: MontezumaClassifierConfig) -> dict[str, Any]:
    """What decides every cell's result; a run folder serves only one set of settings.

    Seeds, methods and threads may change between invocations on the same folder.
    """
    scale = config.resolved_scale()
    classifier = _classifier_config(config, "divdis", 0, 1).to_dict()
    for key in ("method", "seed", "subgoals", "threads", "epochs"):
        classifier.pop(key)
    return {"scale": config.scale, "rooms": [list(step) for step in config.room_steps()],
            "room_counts": list(config.counts()), "eval_rooms": list(LADDER_ROOMS),
            "classifier": classifier, "epochs": scale.epochs, "steps": scale.steps,
            "threshold": THRESHOLD,
            "collection": {"train": {**asdict(scale.train), "seed": DATASET_SEEDS["train"]},
                           "eval": {**asdict(scale.eval), "seed": DATASET_SEEDS["eval"]},
                           "unlabeled": {**asdict(scale.unlabeled),
                                         "seed": DATASET_SEEDS["unlabeled"]}}}


def _classifier_config(config: MontezumaClassifierConfig, method: str, seed: int,
                       epochs: int) -> Any:
    """The Montezuma preset with this experiment's method, seed, arch, epochs and members."""
    from hypcli.classifiers import resolve_config

    return resolve_config("montezuma", method=method, seed=seed, arch=config.resolved_scale().arch,
                          epochs=epochs, members=config.members, threads=config.threads,
                          diversity_weight=config.diversity_weight,
                          marginal_weight=config.marginal_weight, subgoals=(SUBGOAL,))


# -- data -----------------------------------------------------------------------------------

def collect_config(scale: str, dataset: str, out: Path,
                   rooms: tuple[int | tuple[int, ...], ...] = PAPER_ROOM_STEPS) -> MontezumaCollectConfig:
    """The collection of one of the experiment's datasets at `scale`: train (the rooms of the
    order `rooms`), eval and confirm (every ladder room, at the evaluation density) or unlabeled
    (all 24 rooms), each with its own seed (`DATASET_SEEDS`)."""
    density = known(CLASSIFIER_SCALES, scale, "scale")
    if dataset not in DATASET_SEEDS:
        raise HypError(f"unknown dataset '{dataset}' (known: {', '.join(DATASET_SEEDS)})")
    chosen = {"train": ([r for step in rooms for r in (step if isinstance(step, (list, tuple)) else [step])],
                        density.train),
              "eval": (list(LADDER_ROOMS), density.eval), "confirm": (list(LADDER_ROOMS), density.eval),
              "unlabeled": (list(range(NUM_ROOMS)), density.unlabeled)}
    room_list, collection = chosen[dataset]
    return MontezumaCollectConfig(rooms=room_list, out=Path(out), unlabeled=dataset == "unlabeled",
                                  seed=DATASET_SEEDS[dataset], force=True, **asdict(collection))


def open_data(config: MontezumaClassifierConfig, paths: dict[str, Path]) -> dict[str, SubgoalDataset]:
    """The datasets `paths` names (train, eval, unlabeled), each checked to be the collection this
    experiment's scale and room order need."""
    found: dict[str, SubgoalDataset] = {}
    for name, path in paths.items():
        wanted = collect_config(config.scale, name, path, config.rooms)
        ds = open_dataset(Path(path))
        recorded = json.loads(ds.attrs.get("collection_config", "{}"))
        for key in ("rooms", "unlabeled", "seed", *asdict(Collection())):
            if recorded.get(key) != getattr(wanted, key):
                raise HypError(f"{path} was collected with {key} = {recorded.get(key)!r}, this run "
                               f"needs {getattr(wanted, key)!r}")
        if ds.domain != "montezuma":
            raise HypError(f"{path} is a {ds.domain} dataset, expected montezuma")
        found[name] = ds
    return found


def training_data(data: dict[str, SubgoalDataset], rooms: list[int], method: str) -> Any:
    """The labeled states of `rooms`, and (divdis, dbat) the unlabeled states of every other
    room, rooms without ladders included."""
    from hypcli.classifiers import TrainingData
    from hypcli.classifiers.train import file_record

    train = data["train"]
    pick = np.isin(train.state["room"], rooms)
    labels = train.labels[SUBGOAL][pick]
    if not (labels == 1).any() or not (labels == 0).any():
        raise HypError(f"rooms {','.join(map(str, rooms))} gave {int((labels == 1).sum())} positive "
                       f"and {int((labels == 0).sum())} negative states: cannot train on them")
    records = [file_record(train, "labeled", int(pick.sum()), rooms=rooms)]
    unlabeled = None
    if method in UNLABELED_METHODS:
        unl = data["unlabeled"]
        others = sorted(set(range(NUM_ROOMS)) - set(rooms))
        upick = np.isin(unl.state["room"], others)
        unlabeled = np.ascontiguousarray(unl.observations[upick])
        records.append(file_record(unl, "unlabeled", int(upick.sum()), rooms=others))
    return TrainingData(np.ascontiguousarray(train.observations[pick]),
                        labels[:, None].astype(np.int8), (SUBGOAL,), unlabeled, records)


# -- scoring --------------------------------------------------------------------------------

def member_scores(prob: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per member (columns of `prob`, (N, k)): accuracy and balanced accuracy at THRESHOLD
    (`hypcli.classifiers.evaluate.binary_metrics`; balanced accuracy is the mean of the
    true-positive and true-negative rates, with one class absent the rate of the class present)."""
    from hypcli.classifiers.evaluate import binary_metrics

    labels = truth.astype(np.int8)
    metrics = [binary_metrics(prob[:, m], labels, THRESHOLD) for m in range(prob.shape[1])]
    return (np.array([m["accuracy"] for m in metrics], dtype=float),
            np.array([m["balanced_accuracy"] for m in metrics], dtype=float))


def score_run(run: Any, eval_data: SubgoalDataset, train_rooms: list[int]) -> dict[str, Any]:
    """Score every member of a ClimbDownLadder classifier run on `eval_data`.

    The best member is the one of highest balanced accuracy on all ladder rooms (its plain
    accuracy is reported too, and so is the highest plain accuracy of any member). A run for
    another domain, or without ClimbDownLadder, is a one-line HypError.
    """
    if run.domain != "montezuma":
        raise HypError(f"{run.path}: a classifier run for domain {run.domain}, this experiment "
                       f"needs montezuma ({SUBGOAL})")
    prob = run.predict(eval_data.observations, SUBGOAL)
    truth = eval_data.labels[SUBGOAL] == 1
    room = eval_data.state["room"]
    accuracy, balanced = member_scores(prob, truth)
    best = int(np.argmax(balanced))
    unseen = ~np.isin(room, train_rooms)
    unseen_acc, unseen_bal = member_scores(prob[unseen], truth[unseen]) if unseen.any() \
        else (np.full(prob.shape[1], np.nan), np.full(prob.shape[1], np.nan))
    per_room = {}
    for r in np.unique(room):
        here = room == r
        per_room[str(int(r))] = float(((prob[here, best] > THRESHOLD) == truth[here]).mean())
    return {"best_member": best, "best_balanced_accuracy": float(balanced[best]),
            "best_member_accuracy": float(accuracy[best]),
            "best_accuracy": float(accuracy.max()), "best_accuracy_member": int(np.argmax(accuracy)),
            "mean_member_balanced_accuracy": float(balanced.mean()),
            "unseen_best_balanced_accuracy": float(unseen_bal[best]),
            "unseen_max_balanced_accuracy": float(np.nanmax(unseen_bal)) if unseen.any() else math.nan,
            "member_accuracy": [float(a) for a in accuracy],
            "member_balanced_accuracy": [float(b) for b in balanced],
            "member_unseen_balanced_accuracy": [float(b) for b in unseen_bal],
            "best_member_room_accuracy": per_room,
            "eval_states": int(len(truth)), "eval_positives": int(truth.sum()),
            "eval_unseen_states": int(unseen.sum())}


# -- one cell: the stage the sweep and the command run ---------------------------------------

def run_cell(config: MontezumaClassifierConfig, folder: Path) -> Path:
    """Train (or continue, or reopen) one cell's classifier in `folder`/classifier and score it
    on the evaluation set; the cell's record, run.json, holds the scores ("result")."""
    from hypcli.classifiers.train import continue_training

    config = replace(check_config(config), threads=torch.get_num_threads())
    [method], [seed], [n_rooms] = config.methods, config.seeds, config.counts()
    steps = config.room_steps()
    rooms = [r for step in steps[:n_rooms] for r in step]
    data = open_data(config, {name: Path(p) for name, p in config.data.items()})
    record = {k: v for k, v in settings(config).items() if k != "room_counts"}
    cell = RunFolder.open(folder, CELL_FORMAT, CELL_VERSION, CELL_WHAT,
                          {**record, "method": method, "seed": seed, "n_rooms": n_rooms,
                           "data": config.data})
    batch = _classifier_config(config, method, seed, 1).batch_size
    pick = np.isin(data["train"].state["room"], rooms)
    steps_per_epoch = -(-int(pick.sum()) // batch)
    epochs = config.resolved_scale().cell_epochs(int(pick.sum()), batch)
    start = time.perf_counter()
    run = continue_training(_classifier_config(config, method, seed, epochs),
                            training_data(data, rooms, method), Path(folder) / "classifier",
                            keep_checkpoint=False, show_progress=False)
    cell.complete(result={
        "key": Path(folder).name, "method": method, "seed": seed, "n_rooms": n_rooms, "rooms": rooms,
        "added_rooms": list(steps[n_rooms - 1]), "k": run.k, "epochs": epochs,
        "steps": epochs * steps_per_epoch, "train_states": int(pick.sum()),
        "train_positives": int((data["train"].labels[SUBGOAL][pick] == 1).sum()),
        "classifier_run": "classifier", "train_seconds": float(run.record.get("train_seconds", 0.0)),
        "torch_threads": torch.get_num_threads(), **score_run(run, data["eval"], rooms),
        "cell_seconds": round(time.perf_counter() - start, 3), "settings": record})
    return Path(folder)


def read_cells(root: Path, fmt: str = CELL_FORMAT) -> list[dict[str, Any]]:
    """The one reader of the experiments' results: every complete cell of format `fmt` (a
    classifier or an option cell) under `root`, its run.json "result" with "folder" added."""
    return [{**record["result"], "folder": str(path.parent)}
            for path, record in find_records(root, RECORD, fmt)
            if record.get("status") == COMPLETE and isinstance(record.get("result"), dict)]


# -- the command's grid ----------------------------------------------------------------------

def grid_stages(config: MontezumaClassifierConfig) -> list[dict[str, Any]]:
    """The command's grid as sweep stages (spec entries): the three datasets, then one cell per
    step count, seed and method (step count outermost)."""
    fixed = {k: v for k, v in jsonable(config).items()
             if k not in ("out", "force", "show_progress", "seeds", "methods", "room_counts", "data",
                          "threads")}
    data = {name: {"ref": "data", "where": {"dataset": name}} for name in ("train", "eval", "unlabeled")}
    return [{"name": "data", "type": "collect-montezuma", "over": ["dataset"],
             "axes": {"dataset": ["train", "eval", "unlabeled"]}, "key": "{dataset}",
             "params": {"scale": config.scale, "dataset": "{dataset}", "rooms": fixed["rooms"]}},
            {"name": "cells", "type": "montezuma-classifier", "over": ["n_rooms", "seed", "method"],
             "axes": {"n_rooms": list(config.counts()), "seed": list(config.seeds),
                      "method": list(config.methods)},
             "key": "n{n_rooms}-{method}-s{seed}",
             "params": {**fixed, "method": "{method}", "seed": "{seed}", "n_rooms": "{n_rooms}",
                        **data}}]


def read_experiment(folder: Path) -> list[dict[str, Any]]:
    """The finished cells of a `hyp montezuma-classifier` run folder (what `hyp
    montezuma-policy` builds on); a single classifier run is refused by name."""
    try:
        RunFolder(folder, EXPERIMENT_FORMAT, EXPERIMENT_VERSION, WHAT).read()
    except HypError:
        from hypcli.classifiers.run import read_run_record

        try:
            run = read_run_record(Path(folder))
        except HypError:
            raise HypError(f"{folder}: not a {WHAT} (no readable run.json of one)") from None
        raise HypError(f"{folder} is a single {run.get('domain')} classifier run; --classifiers takes "
                       f"the folder of `hyp montezuma-classifier`") from None
    cells = read_cells(Path(folder) / "cells")
    if not cells:
        raise HypError(f"{folder}: the classifier experiment has no finished cells")
    return cells


# -- results --------------------------------------------------------------------------------

CSV_COLUMNS = ("method", "seed", "n_rooms", "added_rooms", "rooms", "k", "epochs", "steps",
               "train_states", "train_positives", "best_member", "best_balanced_accuracy", "best_member_accuracy",
               "best_accuracy", "best_accuracy_member", "mean_member_balanced_accuracy",
               "unseen_best_balanced_accuracy", "unseen_max_balanced_accuracy", "eval_states",
               "eval_positives", "eval_unseen_states", "train_seconds", "torch_threads",
               "classifier_run")
SUMMARY_METRICS = ("best_balanced_accuracy", "best_accuracy", "unseen_best_balanced_accuracy")


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean and (population) std over seeds per method and room count."""
    summary = []
    for method in EXPERIMENT_METHODS:
        for n in sorted({r["n_rooms"] for r in rows if r["method"] == method}):
            group = [r for r in rows if r["method"] == method and r["n_rooms"] == n]
            entry: dict[str, Any] = {"method": method, "n_rooms": n, "seeds": len(group),
                                     "added_rooms": group[0]["added_rooms"]}
            for metric in SUMMARY_METRICS:
                values = np.array([r[metric] for r in group], dtype=float)
                entry[f"{metric}_mean"] = float(np.mean(values))
                entry[f"{metric}_std"] = float(np.std(values))
            summary.append(entry)
    return summary


def setting(method: str, classifier: dict[str, Any]) -> dict[str, Any]:
    """What distinguishes a method's run: the weights that act on it (none for cnn, standard)."""
    weight = float(classifier["diversity_weight"]) if method in ("divdis", "dbat") else None
    marginal = float(classifier.get("marginal_weight", 0.0)) if method == "divdis" else None
    parts = [method] + ([f"weight {weight:g}"] if weight is not None else []) \
        + ([f"marginal {marginal:g}"] if marginal is not None else [])
    return {"setting": ", ".join(parts), "method": method, "diversity_weight": weight,
            "marginal_weight": marginal}
