"""The Montezuma classifier experiment (Figure 2) on a tiny budget: outputs, resume, bad input."""

from __future__ import annotations

import csv
import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from hypcli.errors import HypError
from hypcli.envs.ladders import LADDER_ROOMS, PAPER_ROOM_STEPS
from hypcli.experiments.montezuma_classifier import (SCALES, MontezumaClassifierConfig, _classifier_config,
                                                     check_config, collect_data, grid, member_scores,
                                                     run_montezuma_classifier, training_data)

TINY = dict(scale="demo", seeds=(0,), rooms=(1, 0), epochs=1, members=2, show_progress=False)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("mzc") / "run"
    return run_montezuma_classifier(MontezumaClassifierConfig(out=out, **TINY))


def _cells(folder: Path) -> dict[str, dict]:
    return {p.stem: json.loads(p.read_text()) for p in sorted((folder / "cells").glob("*.json"))}


def test_tiny_run_writes_csv_json_and_figure(tiny_run: Path) -> None:
    rows = list(csv.DictReader((tiny_run / "results.csv").open()))
    assert sorted((r["method"], r["n_rooms"]) for r in rows) == sorted(
        (m, n) for m in ("cnn", "standard", "divdis") for n in ("1", "2"))
    for row in rows:
        assert 0.0 <= float(row["best_balanced_accuracy"]) <= 1.0
        assert int(row["k"]) == (1 if row["method"] == "cnn" else 2)
    assert {r["rooms"] for r in rows} == {"1", "1 0"}
    record = json.loads((tiny_run / "results.json").read_text())
    assert record["provenance"]["git_commit"] and record["settings"]["rooms"] == [[1], [0]]
    assert record["settings"]["classifier"]["lr"] == 5e-4  # the Montezuma preset
    assert record["settings"]["classifier"]["diversity_weight"] == 3e-4
    assert len(record["summary"]) == 6 and all(e["seeds"] == 1 for e in record["summary"])
    cell = record["cells"][0]
    # scored on every ladder room of the evaluation set, trained rooms and unseen rooms alike
    assert set(cell["best_member_room_accuracy"]) == {str(r) for r in record["settings"]["eval_rooms"]}
    assert cell["eval_unseen_states"] < cell["eval_states"]
    assert (tiny_run / "figure2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # divdis saw unlabeled states of every room but the training rooms, and never room 1
    data = json.loads((tiny_run / "classifiers" / "n1-divdis-s0" / "data.json").read_text())
    unlabeled = [d for d in data["datasets"] if d["used_as"] == "unlabeled"][0]
    assert 1 not in unlabeled["rooms"] and len(unlabeled["rooms"]) == 23


def test_resume_skips_finished_cells(tiny_run: Path, tmp_path: Path) -> None:
    copy = tmp_path / "run"
    shutil.copytree(tiny_run, copy)
    before = _cells(copy)
    stamps = {p: p.stat().st_mtime_ns for p in (copy / "classifiers").rglob("model.pt")
              if p.parent.name != "n2-standard-s0"}
    # one cell lost: only it is trained again, and it comes out the same (deterministic)
    (copy / "cells" / "n2-standard-s0.json").unlink()
    shutil.rmtree(copy / "classifiers" / "n2-standard-s0")
    run_montezuma_classifier(MontezumaClassifierConfig(out=copy, **TINY))
    after = _cells(copy)
    for key in before:
        for field in ("best_balanced_accuracy", "member_accuracy", "best_member"):
            assert after[key][field] == before[key][field], (key, field)
    changed = [p for p, t in stamps.items() if p.stat().st_mtime_ns != t]
    assert len(stamps) == 5 and changed == [] and (copy / "classifiers" / "n2-standard-s0" / "model.pt").is_file()
    # nothing left to do: no training, no collection
    start = time.perf_counter()
    run_montezuma_classifier(MontezumaClassifierConfig(out=copy, **TINY))
    assert time.perf_counter() - start < 10
    # other settings in the same folder are refused
    with pytest.raises(HypError, match="epochs"):
        run_montezuma_classifier(MontezumaClassifierConfig(out=copy, **{**TINY, "epochs": 2}))


def test_classifier_run_of_the_wrong_domain_is_one_line(tiny_run: Path, tmp_path: Path) -> None:
    from hypcli.classifiers import TrainingData, resolve_config, train_classifiers

    copy = tmp_path / "run"
    shutil.copytree(tiny_run, copy)
    (copy / "cells" / "n1-cnn-s0.json").unlink()
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, (8, 3, 84, 84), dtype=np.uint8)
    labels = np.array([[0], [1]] * 4, dtype=np.int8)
    train_classifiers(resolve_config("minigrid", method="cnn", arch="small", epochs=1),
                      TrainingData(frames, labels, ("CollectRedKey",)),
                      copy / "classifiers" / "n1-cnn-s0", force=True, show_progress=False)
    with pytest.raises(HypError) as info:
        run_montezuma_classifier(MontezumaClassifierConfig(out=copy, **TINY))
    message = str(info.value)
    assert "minigrid" in message and "montezuma" in message and "\n" not in message


def hyp(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "hypcli", *args], capture_output=True, text=True,
                          timeout=120, env={**os.environ, "COLUMNS": "200"})


@pytest.mark.parametrize("rooms, words", [("1,99", "unknown room 99"), ("1,x", "cannot read rooms")])
def test_bad_rooms_give_one_line(tmp_path: Path, rooms: str, words: str) -> None:
    result = hyp("montezuma-classifier", "--rooms", rooms, "--out", str(tmp_path / "r"), "--quiet")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], result.stderr
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize("rooms, words", [((1, 8), "room 8 has no ladder"),
                                          ((0, 1), "first step (0) has no ladder base"),
                                          ((1, 4, 1), "names a room twice")])
def test_bad_room_orders(tmp_path: Path, rooms: tuple[int, ...], words: str) -> None:
    with pytest.raises(HypError) as info:
        run_montezuma_classifier(MontezumaClassifierConfig(out=tmp_path / "r", rooms=rooms))
    assert words in str(info.value) and "\n" not in str(info.value)
    assert not (tmp_path / "r").exists()


def test_bad_scale_and_method() -> None:
    with pytest.raises(HypError, match="unknown scale 'huge'"):
        run_montezuma_classifier(MontezumaClassifierConfig(scale="huge"))
    with pytest.raises(HypError, match="unknown method 'jtt' for this experiment"):
        run_montezuma_classifier(MontezumaClassifierConfig(methods=("jtt",)))


def test_member_scores() -> None:
    truth = np.array([1, 1, 0, 0, 0, 0], dtype=bool)
    prob = np.array([[0.9, 0.1], [0.8, 0.2], [0.1, 0.1], [0.7, 0.2], [0.2, 0.3], [0.0, 0.4]])
    accuracy, balanced = member_scores(prob, truth)
    np.testing.assert_allclose(accuracy, [5 / 6, 4 / 6])
    np.testing.assert_allclose(balanced, [(1 + 0.75) / 2, (0 + 1) / 2])  # always-negative: 0.5


def test_demo_scale_trains_a_fixed_number_of_steps() -> None:
    demo = SCALES["demo"]
    assert demo.cell_epochs(447, 64) * 7 >= demo.steps  # one room: 7 steps per epoch
    assert demo.cell_epochs(1367, 64) == 3
    assert replace(demo, epochs=4).cell_epochs(10, 64) == 4


def test_the_default_steps_are_the_authors_and_cover_every_ladder_room() -> None:
    config = check_config(MontezumaClassifierConfig())
    assert config.room_steps() == PAPER_ROOM_STEPS and len(config.room_steps()) == 7
    assert [s[-1] for s in PAPER_ROOM_STEPS] == [1, 6, 10, 9, 21, 19, 22]  # the positive rooms' order
    assert sorted(r for s in PAPER_ROOM_STEPS for r in s) == sorted(LADDER_ROOMS)
    assert SCALES["paper"].epochs == 130 and config.methods == ("cnn", "standard", "divdis")


def test_room_steps_and_counts_give_the_cells() -> None:
    config = check_config(MontezumaClassifierConfig(rooms=(1, (2, 6), [0, 4, 10]), room_counts=(3, 1),
                                                    seeds=(0,), methods=("dbat", "cnn")))
    cells = grid(config)
    assert [(c.n_rooms, c.method, c.rooms, c.added) for c in cells] == [
        (1, "cnn", (1,), (1,)), (1, "dbat", (1,), (1,)),
        (3, "cnn", (1, 2, 6, 0, 4, 10), (0, 4, 10)), (3, "dbat", (1, 2, 6, 0, 4, 10), (0, 4, 10))]
    for counts in ((0,), (4,), (1, 1)):
        with pytest.raises(HypError, match="give distinct step counts from 1 to 3"):
            check_config(MontezumaClassifierConfig(rooms=(1, (2, 6), (0, 4, 10)), room_counts=counts))
    with pytest.raises(HypError, match="a room step names no room"):
        check_config(MontezumaClassifierConfig(rooms=(1, ())))


def test_weights_reach_the_classifier_and_dbat_sees_unlabeled_rooms(tiny_run: Path) -> None:
    config = check_config(MontezumaClassifierConfig(out=tiny_run, **{**TINY, "methods": ("dbat",)},
                                                    diversity_weight=0.5, marginal_weight=1.0))
    classifier = _classifier_config(config, "divdis", 0, 1)
    assert (classifier.diversity_weight, classifier.marginal_weight, classifier.members) == (0.5, 1.0, 2)
    assert _classifier_config(check_config(MontezumaClassifierConfig()), "divdis", 0, 1).diversity_weight == 3e-4
    data = training_data(collect_data(config), [1], "dbat")
    assert data.unlabeled is not None and data.records[1]["rooms"] == [r for r in range(24) if r != 1]
    assert training_data(collect_data(config), [1], "standard").unlabeled is None
    with pytest.raises(HypError, match="diversity_weight must be a finite number >= 0"):
        check_config(MontezumaClassifierConfig(diversity_weight=-1.0))


def test_cli_reads_grouped_room_steps() -> None:
    from hypcli.cli import format_room_steps, parse_room_steps

    assert parse_room_steps("1,2+6,0+4+10") == (1, (2, 6), (0, 4, 10))
    assert format_room_steps(PAPER_ROOM_STEPS) == "1,2+6,0+4+10,3+9,7+13+21,5+11+19,14+22"
    with pytest.raises(HypError, match="cannot read rooms '1,2\\+x'"):
        parse_room_steps("1,2+x")
