"""The diversity study's table: settings read from each run, means and advantages over cnn per
seed, the best setting, its files, and its row in the report."""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from hypcli.data.schema import open_dataset
from hypcli.errors import HypError
from hypcli.experiments.stages.montezuma.diversity import (CONFIRM_SEED, best_advantage, confirm,
                                                           diversity_table, read_cells, write_study)

# best-member balanced accuracy per (method, seed) at step count 1, and at 7 for cnn
VALUES = {("cnn", 0): 0.50, ("cnn", 1): 0.52, ("cnn", 2): 0.54,
          ("standard", 0): 0.55, ("standard", 1): 0.53, ("standard", 2): 0.57,
          ("divdis", 0): 0.70, ("divdis", 1): 0.60, ("divdis", 2): 0.65}


# the fresh set's density: a few placements and walks in room 1
TINY_EVAL = {"offset": 6, "placement_steps": 1, "explore_episodes": 1, "explore_steps": 6}


def _train(folder: Path, frames: np.ndarray, labels: np.ndarray, members: int) -> None:
    from hypcli.classifiers import TrainingData, resolve_config, train_classifiers

    cfg = resolve_config("montezuma", method="cnn" if members == 1 else "standard", arch="small",
                         epochs=1, members=None if members == 1 else members,
                         subgoals=("ClimbDownLadder",))
    train_classifiers(cfg, TrainingData(frames, labels, ("ClimbDownLadder",)), folder, show_progress=False)


def _run(root: Path, name: str, methods: tuple[str, ...], weight: float, marginal: float,
         climb: tuple[np.ndarray, np.ndarray]) -> None:
    """A stage of classifier cells with the VALUES above, and real tiny classifier runs behind
    them: cnn cells share one single-member run, the others one 2-member run (seed s chooses
    member s % 2)."""
    cells = [{"key": f"n{n}-{m}-s{s}", "method": m, "seed": s, "n_rooms": n, "added_rooms": [1],
              "best_balanced_accuracy": VALUES[(m, s)] if n == 1 else 0.9,
              "classifier_run": "../cnn" if m == "cnn" else "../pair",
              "best_member": 0 if m == "cnn" else s % 2, "eval_states": 10, "eval_positives": 2,
              "settings": {"scale": "study", "rooms": [[1]] * 7, "eval_rooms": [1],
                           "classifier": {"diversity_weight": weight, "marginal_weight": marginal}}}
             for m in methods for s in (0, 1, 2) for n in (1, 7) if n == 1 or s < 2]
    folder = root / name
    for cell in cells:
        cell["best_accuracy"] = cell["unseen_best_balanced_accuracy"] = cell["best_balanced_accuracy"]
        (folder / cell["key"]).mkdir(parents=True)
        (folder / cell["key"] / "run.json").write_text(json.dumps({
            "format": "hypcli.experiments.montezuma_classifier.cell", "schema_version": 1,
            "status": "complete", "result": cell}))
    for run, members in (("cnn", 1), ("pair", 2)):
        if any(c["classifier_run"] == f"../{run}" for c in cells):
            _train(folder / run, *climb, members)


@pytest.fixture(scope="module")
def confirm_set(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A fresh labeled set of room 1 as `collect-montezuma` writes the confirm dataset."""
    from hypcli.data.collect_montezuma import MontezumaCollectConfig, collect_montezuma

    out = tmp_path_factory.mktemp("confirm") / "data.h5"
    return collect_montezuma(MontezumaCollectConfig(rooms=[1], out=out, seed=CONFIRM_SEED, **TINY_EVAL),
                             show_progress=False).path


@pytest.fixture(scope="module")
def study_runs(tmp_path_factory: pytest.TempPathFactory, ladder_climb) -> Path:
    root = tmp_path_factory.mktemp("study") / "runs"
    _run(root, "baselines", ("cnn", "standard"), 3e-4, 0.0, ladder_climb)
    _run(root, "divdis/w1-m1", ("divdis",), 1.0, 1.0, ladder_climb)
    (root / "other").mkdir()
    (root / "other" / "run.json").write_text('{"format": "something else"}')
    return root


def test_table_means_advantages_and_best(study_runs: Path) -> None:
    cells, sources = read_cells([study_runs])
    assert len(sources) == len(cells) == 15  # the other format is skipped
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


def test_confirm_scores_each_chosen_member_on_the_fresh_set(study_runs: Path, ladder_climb) -> None:
    from hypcli.classifiers import load_classifier_run
    from hypcli.classifiers.evaluate import binary_metrics

    frames, labels = ladder_climb
    fresh = SimpleNamespace(observations=frames, labels={"ClimbDownLadder": labels[:, 0]})
    cells, _ = read_cells([study_runs])
    confirm(cells, fresh)
    for c in cells:
        if c["n_rooms"] != 1:
            assert "confirmed" not in c
            continue
        prob = load_classifier_run(c["run"]).predict(frames, "ClimbDownLadder")[:, c["best_member"]]
        assert c["confirmed"] == binary_metrics(prob, labels[:, 0], 0.5)["balanced_accuracy"]
    rows = {(r["setting"], r["n_rooms"]): r for r in diversity_table(cells)}
    divdis, cnn = rows[("divdis, weight 1, marginal 1", 1)], rows[("cnn", 1)]
    members = [c["confirmed"] for c in cells if c["method"] == "divdis" and c["n_rooms"] == 1]
    assert divdis["confirmed_mean"] == pytest.approx(np.mean(members))
    assert divdis["confirmed_advantage_mean"] == pytest.approx(np.mean(members) - cnn["confirmed_mean"])
    assert np.isnan(rows[("divdis, weight 1, marginal 1", 7)]["confirmed_mean"])


def test_study_files_and_report_row(study_runs: Path, confirm_set: Path, tmp_path: Path) -> None:
    from hypcli.experiments.reporting.report import write_report

    out = write_study([study_runs / "baselines", study_runs / "divdis"], tmp_path / "study", confirm_set)
    fresh = open_dataset(confirm_set, load_observations=False)
    assert set(np.unique(fresh.state["room"])) == {1}
    rows = list(csv.DictReader((out / "diversity.csv").open()))
    assert len(rows) == 6 and rows[0]["n_rooms"] == "1" and rows[0]["confirmed_mean"] != "nan"
    record = json.loads((out / "diversity.json").read_text())
    assert record["format"] == "hypcli.experiments.montezuma_diversity"
    assert record["best_one_room"]["setting"] == "divdis, weight 1, marginal 1"
    assert (out / "diversity.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    shutil.copytree(out, study_runs / "study")
    report = write_report(study_runs, tmp_path / "report").read_text()
    row = next(line for line in report.splitlines() if line.startswith("| Diversity study"))
    best = record["best_one_room"]
    assert "divdis, weight 1, marginal 1" in row and "+0.130" in row
    assert f"{best['confirmed_advantage_mean']:+.3f}" in row and "fresh" in row
    holds = best["confirmed_advantage_mean"] >= 0.05
    assert ("**holds**" if holds else "**does not hold**") in row
    assert (tmp_path / "report" / "diversity.png").is_file()


def test_no_results_is_one_line(tmp_path: Path, study_runs: Path) -> None:
    from hypcli.experiments.stages.table import STAGE_TYPES

    with pytest.raises(HypError, match="no Montezuma classifier cells under"):
        read_cells([tmp_path])
    with pytest.raises(HypError, match="montezuma-diversity: 'runs'"):
        STAGE_TYPES["montezuma-diversity"].build({}, tmp_path)
    with pytest.raises(HypError, match="not a confirm set"):
        write_study([study_runs / "baselines"], tmp_path / "study", _training_set(tmp_path))


def _training_set(tmp_path: Path) -> Path:
    from hypcli.data.collect_montezuma import MontezumaCollectConfig, collect_montezuma

    return collect_montezuma(MontezumaCollectConfig(rooms=[1], out=tmp_path / "train.h5", seed=0,
                                                    **TINY_EVAL), show_progress=False).path
