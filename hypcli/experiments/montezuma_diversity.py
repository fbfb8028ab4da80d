"""The diversity study: does any diversity setting give the ensembles the one-room advantage
over a single CNN that the paper's Figure 2 shows?

Each setting (a method and its weights) is one `hyp montezuma-classifier` run, trained after
the first and the last room step only. This module pools the runs' cells and tabulates, per
setting and step count, the best member's balanced accuracy on all ladder rooms (mean and
standard error over seeds) and its advantage over the CNN of the same seed and step count.
The weights are read from each run's recorded classifier settings, so a table row always
names what was trained. No label of the evaluation set is used in training.

Output folder: diversity.csv, diversity.json (rows, the runs read, provenance) and
diversity.png.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from hypcli.errors import HypError
from hypcli.provenance import find_records, provenance, write_csv, write_json

FORMAT = "hypcli.experiments.montezuma_diversity"
CLASSIFIER_FORMAT = "hypcli.experiments.montezuma_classifier"
METRIC = "best_balanced_accuracy"
COLUMNS = ("setting", "method", "diversity_weight", "marginal_weight", "n_rooms", "seeds",
           "mean", "se", "advantage_mean", "advantage_se", "advantage_seeds")


def setting(method: str, classifier: dict[str, Any]) -> dict[str, Any]:
    """What distinguishes a method's run: the weights that act on it (none for cnn, standard)."""
    weight = float(classifier["diversity_weight"]) if method in ("divdis", "dbat") else None
    marginal = float(classifier.get("marginal_weight", 0.0)) if method == "divdis" else None
    parts = [method] + ([f"weight {weight:g}"] if weight is not None else []) \
        + ([f"marginal {marginal:g}"] if marginal is not None else [])
    return {"setting": ", ".join(parts), "method": method, "diversity_weight": weight,
            "marginal_weight": marginal}


def read_cells(folders: list[Path]) -> tuple[list[dict[str, Any]], list[str]]:
    """Every finished cell of the classifier experiments under `folders`, with its setting."""
    cells, sources = [], []
    for folder in folders:
        for path, record in find_records(folder, "results.json", CLASSIFIER_FORMAT):
            classifier = record["settings"]["classifier"]
            sources.append(str(path))
            for cell in record["cells"]:
                cells.append({**setting(cell["method"], classifier), "seed": cell["seed"],
                              "n_rooms": cell["n_rooms"], "value": float(cell[METRIC])})
    if not cells:
        raise HypError(f"no `hyp montezuma-classifier` results under {', '.join(map(str, folders))}")
    return cells, sources


def _mean_se(values: list[float]) -> tuple[float, float]:
    a = np.asarray(values, dtype=float)
    return float(a.mean()), float(a.std(ddof=1) / np.sqrt(len(a))) if len(a) > 1 else float("nan")


def diversity_table(cells: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per setting and step count: mean and s.e. over seeds of the best member's
    balanced accuracy, and of its advantage over the CNN at the same seed and step count."""
    cnn = {(c["seed"], c["n_rooms"]): c["value"] for c in cells if c["method"] == "cnn"}
    groups: dict[tuple[str, int], list[dict[str, Any]]] = {}
    for c in cells:
        groups.setdefault((c["setting"], c["n_rooms"]), []).append(c)
    rows = []
    for (name, n_rooms), group in sorted(groups.items(), key=lambda kv: (kv[0][1], kv[0][0])):
        by_seed = {c["seed"]: c["value"] for c in group}
        mean, se = _mean_se(list(by_seed.values()))
        gains = [v - cnn[(s, n_rooms)] for s, v in by_seed.items() if (s, n_rooms) in cnn]
        gain, gain_se = _mean_se(gains) if gains else (float("nan"), float("nan"))
        rows.append({**{k: group[0][k] for k in ("setting", "method", "diversity_weight", "marginal_weight")},
                     "n_rooms": n_rooms, "seeds": len(by_seed), "mean": mean, "se": se,
                     "advantage_mean": gain, "advantage_se": gain_se, "advantage_seeds": len(gains)})
    return rows


def best_advantage(rows: list[dict[str, Any]], n_rooms: int = 1) -> dict[str, Any] | None:
    """The ensemble setting with the largest mean advantage over the CNN at `n_rooms` steps."""
    ensembles = [r for r in rows if r["n_rooms"] == n_rooms and r["method"] != "cnn"
                 and np.isfinite(r["advantage_mean"])]
    return max(ensembles, key=lambda r: r["advantage_mean"]) if ensembles else None


def write_study(folders: list[Path], out: Path) -> Path:
    """Tabulate and draw the study of the runs under `folders` into the folder `out`."""
    from hypcli.experiments.plots_montezuma import diversity_figure

    cells, sources = read_cells(folders)
    rows = diversity_table(cells)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(out / "diversity.csv", COLUMNS, rows)
    write_json(out / "diversity.json", {"format": FORMAT, "metric": METRIC, "rows": rows,
                                        "best_one_room": best_advantage(rows), "results": sources,
                                        "provenance": provenance()})
    diversity_figure(rows, out / "diversity.png")
    return out
