"""The diversity study: does any diversity setting give the ensembles the one-room advantage
over a single CNN that the paper's Figure 2 shows?

Each setting (a method and its weights) is a stage of classifier cells, trained after the
first and the last room step only. This module pools the cells and tabulates, per
setting and step count, the best member's balanced accuracy on all ladder rooms (mean and
standard error over seeds) and its advantage over the CNN of the same seed and step count.
The weights are read from each run's recorded classifier settings, so a table row always
names what was trained. No label of the evaluation set is used in training.

The evaluation set both picks each run's best member and scores it, and the study then picks
the best of many settings on the same numbers, so its winner is flattered twice. The study
therefore re-scores every one-room run's chosen member on a fresh labeled set of all ladder
rooms (the `collect-montezuma` confirm dataset: collection seed CONFIRM_SEED, the evaluation
set's density; no classifier step has seen it): the `confirmed_*` columns. A setting's edge
that survives there is not selection.

Output folder: diversity.csv, diversity.json (rows, the cells read, provenance), diversity.png.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from hypcli.atomic import write_csv, write_json
from hypcli.errors import HypError
from hypcli.experiments.stages.montezuma.classifier import DATASET_SEEDS, setting
from hypcli.provenance import provenance

FORMAT = "hypcli.experiments.montezuma_diversity"
METRIC = "best_balanced_accuracy"
CONFIRM_SEED = DATASET_SEEDS["confirm"]
CONFIRM_ROOMS = 1  # the step count re-scored: the paper's claim is about one room
COLUMNS = ("setting", "method", "diversity_weight", "marginal_weight", "n_rooms", "seeds",
           "mean", "se", "advantage_mean", "advantage_se", "advantage_seeds",
           "confirmed_mean", "confirmed_se", "confirmed_advantage_mean", "confirmed_advantage_se")


def read_cells(folders: list[Path]) -> tuple[list[dict[str, Any]], list[str]]:
    """Every finished classifier cell under `folders`, with its setting and where its
    classifier run lies; and the cell folders read."""
    from hypcli.experiments.stages.montezuma.classifier import read_cells as classifier_cells

    cells, sources = [], []
    for folder in folders:
        for cell in classifier_cells(folder):
            sources.append(cell["folder"])
            cells.append({**setting(cell["method"], cell["settings"]["classifier"]), "seed": cell["seed"],
                          "n_rooms": cell["n_rooms"], "value": float(cell[METRIC]),
                          "run": Path(cell["folder"]) / cell["classifier_run"],
                          "best_member": int(cell["best_member"])})
    if not cells:
        raise HypError(f"no Montezuma classifier cells under {', '.join(map(str, folders))}")
    return cells, sources


def confirm(cells: list[dict[str, Any]], data: Any) -> None:
    """Score each one-room cell's chosen member on the fresh set (`confirmed`, in place)."""
    from hypcli.classifiers import load_classifier_run
    from hypcli.experiments.stages.montezuma.classifier import SUBGOAL, member_scores

    truth = data.labels[SUBGOAL] == 1
    for c in cells:
        if c["n_rooms"] == CONFIRM_ROOMS:
            prob = load_classifier_run(c["run"]).predict(data.observations, SUBGOAL)
            c["confirmed"] = float(member_scores(prob[:, [c["best_member"]]], truth)[1][0])


def _mean_se(values: list[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=float)
    if not len(a):
        return float("nan"), float("nan")
    return float(a.mean()), float(a.std(ddof=1) / np.sqrt(len(a))) if len(a) > 1 else float("nan")


def diversity_table(cells: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per setting and step count: mean and s.e. over seeds of the best member's
    balanced accuracy, and of its advantage over the CNN at the same seed and step count; the
    same on the fresh set where the cells were confirmed."""
    groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for c in cells:
        groups.setdefault((c["setting"], c["n_rooms"]), []).append(c)
    rows = []
    for (name, n_rooms), group in sorted(groups.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        row = {**{k: group[0][k] for k in ("setting", "method", "diversity_weight", "marginal_weight")},
               "n_rooms": n_rooms, "seeds": len({c["seed"] for c in group})}
        for key, prefix in (("value", ""), ("confirmed", "confirmed_")):
            cnn = {(c["seed"], c["n_rooms"]): c[key] for c in cells if c["method"] == "cnn" and key in c}
            by_seed = {c["seed"]: c[key] for c in group if key in c}
            gains = [v - cnn[(s, n_rooms)] for s, v in by_seed.items() if (s, n_rooms) in cnn]
            row[f"{prefix}mean"], row[f"{prefix}se"] = _mean_se(list(by_seed.values()))
            row[f"{prefix}advantage_mean"], row[f"{prefix}advantage_se"] = _mean_se(gains)
            if not prefix:
                row["advantage_seeds"] = len(gains)
        rows.append(row)
    return rows


def best_advantage(rows: list[dict[str, Any]], n_rooms: int = 1) -> dict[str, Any] | None:
    """The ensemble setting with the largest mean advantage over the CNN at `n_rooms` steps."""
    ensembles = [r for r in rows if r["n_rooms"] == n_rooms and r["method"] != "cnn"
                 and np.isfinite(r["advantage_mean"])]
    return max(ensembles, key=lambda r: r["advantage_mean"]) if ensembles else None


def write_study(folders: list[Path], out: Path, confirm_set: Path) -> Path:
    """Tabulate the runs under `folders`, confirm them on the fresh set `confirm_set` (a
    `collect-montezuma` confirm dataset), and draw the study into the folder `out`."""
    from hypcli.data.schema import open_dataset
    from hypcli.experiments.reporting.plots_montezuma import diversity_figure

    cells, sources = read_cells(folders)
    fresh = open_dataset(Path(confirm_set))
    if json.loads(fresh.attrs.get("collection_config", "{}")).get("seed") != CONFIRM_SEED:
        raise HypError(f"{confirm_set}: not a confirm set (collection seed {CONFIRM_SEED})")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    confirm(cells, fresh)
    rows = diversity_table(cells)
    write_csv(out / "diversity.csv", COLUMNS, rows)
    write_json(out / "diversity.json", {"format": FORMAT, "metric": METRIC, "rows": rows,
                                        "best_one_room": best_advantage(rows),
                                        "confirm_seed": CONFIRM_SEED, "confirm_set": str(confirm_set),
                                        "cells": sources, "provenance": provenance()})
    diversity_figure(rows, out / "diversity.png")
    return out
