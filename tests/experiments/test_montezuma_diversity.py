"""The diversity study's table: settings read from each run, means and advantages over cnn per
seed, the best setting, its files, and its row in the report."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from hypcli.errors import HypError
from hypcli.experiments.montezuma_diversity import best_advantage, diversity_table, read_cells, write_study

# best-member balanced accuracy per (method, seed) at step count 1, and at 7 for cnn
VALUES = {("cnn", 0): 0.50, ("cnn", 1): 0.52, ("cnn", 2): 0.54,
          ("standard", 0): 0.55, ("standard", 1): 0.53, ("standard", 2): 0.57,
          ("divdis", 0): 0.70, ("divdis", 1): 0.60, ("divdis", 2): 0.65}


def _run(root: Path, name: str, methods: tuple[str, ...], weight: float, marginal: float) -> None:
    cells = [{"method": m, "seed": s, "n_rooms": n, "added_rooms": [1],
              "best_balanced_accuracy": VALUES[(m, s)] if n == 1 else 0.9}
             for m in methods for s in (0, 1, 2) for n in (1, 7) if n == 1 or s < 2]
    for cell in cells:
        cell["best_accuracy"] = cell["unseen_best_balanced_accuracy"] = cell["best_balanced_accuracy"]
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "results.json").write_text(json.dumps({
        "format": "hypcli.experiments.montezuma_classifier", "cells": cells, "majority_accuracy": 0.8,
        "settings": {"scale": "study", "rooms": [[1]] * 7, "eval_rooms": [1],
                     "classifier": {"diversity_weight": weight, "marginal_weight": marginal}}}))


@pytest.fixture
def study_runs(tmp_path: Path) -> Path:
    _run(tmp_path / "runs", "baselines", ("cnn", "standard"), 3e-4, 0.0)
    _run(tmp_path / "runs", "divdis/w1-m1", ("divdis",), 1.0, 1.0)
    (tmp_path / "runs" / "other").mkdir()
    (tmp_path / "runs" / "other" / "results.json").write_text('{"format": "something else"}')
    return tmp_path / "runs"


def test_table_means_advantages_and_best(study_runs: Path) -> None:
    cells, sources = read_cells([study_runs])
    assert len(sources) == 2  # the other format is skipped
    rows = {(r["setting"], r["n_rooms"]): r for r in diversity_table(cells)}
    assert set(rows) == {("cnn", 1), ("standard", 1), ("divdis, weight 1, marginal 1", 1),
                         ("cnn", 7), ("standard", 7), ("divdis, weight 1, marginal 1", 7)}
    divdis = rows[("divdis, weight 1, marginal 1", 1)]
    assert divdis["diversity_weight"] == 1.0 and divdis["marginal_weight"] == 1.0 and divdis["seeds"] == 3
    assert divdis["mean"] == pytest.approx(0.65)
    assert divdis["se"] == pytest.approx(np.std([0.70, 0.60, 0.65], ddof=1) / np.sqrt(3))
    gains = [0.70 - 0.50, 0.60 - 0.52, 0.65 - 0.54]  # against the cnn of the same seed
    assert divdis["advantage_mean"] == pytest.approx(np.mean(gains))
    assert divdis["advantage_se"] == pytest.approx(np.std(gains, ddof=1) / np.sqrt(3))
    assert rows[("cnn", 1)]["advantage_mean"] == pytest.approx(0.0)
    assert rows[("standard", 1)]["diversity_weight"] is None  # no weight acts on it
    assert best_advantage(list(rows.values()))["setting"] == "divdis, weight 1, marginal 1"
    assert best_advantage(list(rows.values()), n_rooms=7)["advantage_mean"] == pytest.approx(0.0)


def test_study_files_and_report_row(study_runs: Path, tmp_path: Path) -> None:
    from hypcli.experiments.report import write_report

    out = write_study([study_runs / "baselines", study_runs / "divdis"], study_runs / "study")
    rows = list(csv.DictReader((out / "diversity.csv").open()))
    assert len(rows) == 6 and rows[0]["n_rooms"] == "1"
    record = json.loads((out / "diversity.json").read_text())
    assert record["format"] == "hypcli.experiments.montezuma_diversity"
    assert record["best_one_room"]["setting"] == "divdis, weight 1, marginal 1"
    assert (out / "diversity.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    report = write_report(study_runs, tmp_path / "report").read_text()
    row = next(line for line in report.splitlines() if line.startswith("| Diversity study"))
    assert "divdis, weight 1, marginal 1" in row and "+0.130" in row and "**holds**" in row
    assert (tmp_path / "report" / "diversity.png").is_file()


def test_no_results_is_one_line(tmp_path: Path) -> None:
    from hypcli.experiments.stages import STAGE_TYPES

    with pytest.raises(HypError, match="no `hyp montezuma-classifier` results under"):
        read_cells([tmp_path])
    with pytest.raises(HypError, match="montezuma-diversity: 'runs'"):
        STAGE_TYPES["montezuma-diversity"].build({}, tmp_path)
