"""The Montezuma classifier experiment (Figure 2) on a tiny budget: outputs, resume, bad input."""

from __future__ import annotations

import csv
import json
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
from hypcli.experiments.stages.montezuma.commands import run_montezuma_classifier
from hypcli.experiments.stages.montezuma.classifier import (MontezumaClassifierConfig,
                                                            _classifier_config, check_config,
                                                            grid_stages, member_scores, open_data,
                                                            read_cells, training_data)
from hypcli.experiments.stages.montezuma.config import CLASSIFIER_SCALES

TINY = dict(scale="demo", seeds=(0,), rooms=(1, 0), epochs=1, members=2, show_progress=False)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("mzc") / "run"
    return run_montezuma_classifier(MontezumaClassifierConfig(out=out, **TINY))


def _cells(folder: Path) -> dict[str, dict]:
    return {cell["key"]: cell for cell in read_cells(folder / "cells")}


def _data(folder: Path) -> dict[str, Path]:
    return {name: folder / "data" / name / "data.h5" for name in ("train", "eval", "unlabeled")}


def test_tiny_run_writes_csv_json_and_figure(tiny_run: Path) -> None:
    rows = list(csv.DictReader((tiny_run / "results.csv").open()))
    assert sorted((r["method"], r["n_rooms"]) for r in rows) == sorted(
        (m, n) for m in ("cnn", "standard", "divdis") for n in ("1", "2"))
    for row in rows:
        assert 0.0 <= float(row["best_balanced_accuracy"]) <= 1.0
        assert int(row["k"]) == (1 if row["method"] == "cnn" else 2)
    assert {r["rooms"] for r in rows} == {"1", "1 0"}
    cells = _cells(tiny_run)
    settings = cells["n1-cnn-s0"]["settings"]
    assert json.loads((tiny_run / "run.json").read_text())["provenance"]["git_commit"]
    assert settings["rooms"] == [[1], [0]]
    assert settings["classifier"]["lr"] == 5e-4  # the Montezuma preset
    assert settings["classifier"]["diversity_weight"] == 3e-4
    assert len(cells) == 6 and all(c["seed"] == 0 for c in cells.values())
    cell = cells["n1-cnn-s0"]
    # scored on every ladder room of the evaluation set, trained rooms and unseen rooms alike
    assert set(cell["best_member_room_accuracy"]) == {str(r) for r in settings["eval_rooms"]}
    assert cell["eval_unseen_states"] < cell["eval_states"]
    assert (tiny_run / "figure2.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # divdis saw unlabeled states of every room but the training rooms, and never room 1
    data = json.loads((tiny_run / "cells" / "n1-divdis-s0" / "classifier" / "data.json").read_text())
    unlabeled = [d for d in data["datasets"] if d["used_as"] == "unlabeled"][0]
    assert 1 not in unlabeled["rooms"] and len(unlabeled["rooms"]) == 23


def test_resume_skips_finished_cells(tiny_run: Path) -> None:
    copy = tiny_run  # in place: the cells' configs name their folders, so a copy starts over
    before = _cells(copy)
    stamps = {p: p.stat().st_mtime_ns for p in (copy / "cells").rglob("model.pt")
              if "n2-standard-s0" not in p.parts}
    # one cell lost: only it is trained again, and it comes out the same (deterministic)
    shutil.rmtree(copy / "cells" / "n2-standard-s0")
    run_montezuma_classifier(MontezumaClassifierConfig(out=copy, **TINY))
    after = _cells(copy)
    for key in before:
        for field in ("best_balanced_accuracy", "member_accuracy", "best_member"):
            assert after[key][field] == before[key][field], (key, field)
    changed = [p for p, t in stamps.items() if p.stat().st_mtime_ns != t]
    assert len(stamps) == 5 and changed == []
    assert (copy / "cells" / "n2-standard-s0" / "classifier" / "model.pt").is_file()
    # nothing left to do: no training, no collection
    start = time.perf_counter()
    run_montezuma_classifier(MontezumaClassifierConfig(out=copy, **TINY))
    assert time.perf_counter() - start < 10
    # other settings in the same folder are refused
    with pytest.raises(HypError, match="epochs"):
        run_montezuma_classifier(MontezumaClassifierConfig(out=copy, **{**TINY, "epochs": 2}))


def test_classifier_run_of_the_wrong_domain_is_one_line(tiny_run: Path, tmp_path: Path) -> None:
    """A cell left training whose classifier run is of the other domain is refused in one
    line. On the module's run (no collection of its own), put back as it was afterwards."""
    from hypcli.classifiers import TrainingData, resolve_config, train_classifiers

    kept = tmp_path / "kept"
    shutil.copytree(tiny_run, kept)
    try:
        cell = tiny_run / "cells" / "n1-cnn-s0"
        record = json.loads((cell / "run.json").read_text())
        (cell / "run.json").write_text(json.dumps({**record, "status": "training"}))
        rng = np.random.default_rng(0)
        frames = rng.integers(0, 255, (8, 3, 84, 84), dtype=np.uint8)
        labels = np.array([[0], [1]] * 4, dtype=np.int8)
        train_classifiers(resolve_config("minigrid", method="cnn", arch="small", epochs=1, patch_lookup=False),
                          TrainingData(frames, labels, ("CollectRedKey",)),
                          cell / "classifier", force=True, show_progress=False)
        with pytest.raises(HypError) as info:
            run_montezuma_classifier(MontezumaClassifierConfig(out=tiny_run, **TINY))
    finally:
        shutil.rmtree(tiny_run)
        shutil.copytree(kept, tiny_run)
    message = str(info.value)
    assert "minigrid" in message and "montezuma" in message and "\n" not in message


@pytest.mark.parametrize("rooms, words", [("1,99", "unknown room 99"), ("1,x", "cannot read rooms")])
def test_bad_rooms_give_one_line(tmp_path: Path, monkeypatch, capsys, rooms: str, words: str) -> None:
    from cli_in_process import hyp

    code, _, stderr = hyp(monkeypatch, capsys, "montezuma-classifier", "--rooms", rooms,
                          "--out", tmp_path / "r", "--quiet")
    assert code == 2 and "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], stderr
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
    demo = CLASSIFIER_SCALES["demo"]
    assert demo.cell_epochs(447, 64) * 7 >= demo.steps  # one room: 7 steps per epoch
    assert demo.cell_epochs(1367, 64) == 3
    assert replace(demo, epochs=4).cell_epochs(10, 64) == 4


def test_the_default_steps_are_the_authors_and_cover_every_ladder_room() -> None:
    config = check_config(MontezumaClassifierConfig())
    assert config.room_steps() == PAPER_ROOM_STEPS and len(config.room_steps()) == 7
    assert [s[-1] for s in PAPER_ROOM_STEPS] == [1, 6, 10, 9, 21, 19, 22]  # the positive rooms' order
    assert sorted(r for s in PAPER_ROOM_STEPS for r in s) == sorted(LADDER_ROOMS)
    assert CLASSIFIER_SCALES["paper"].epochs == 130 and config.methods == ("cnn", "standard", "divdis")


def test_room_steps_and_counts_give_the_cells() -> None:
    config = check_config(MontezumaClassifierConfig(rooms=(1, (2, 6), [0, 4, 10]), room_counts=(3, 1),
                                                    seeds=(0,), methods=("dbat", "cnn")))
    from hypcli.experiments.sweep.plan import plan
    from hypcli.experiments.sweep.spec import parse_spec
    import yaml

    spec = parse_spec(yaml.safe_dump({"stages": grid_stages(config)}), "test", Path("/tmp/unused"))
    cells = [c for c in plan(spec) if c.stage.name == "cells"]
    assert [c.key for c in cells] == ["n1-cnn-s0", "n1-dbat-s0", "n3-cnn-s0", "n3-dbat-s0"]
    assert [(c.config["methods"], c.config["room_counts"]) for c in cells] == [
        (["cnn"], [1]), (["dbat"], [1]), (["cnn"], [3]), (["dbat"], [3])]
    assert {c.config["data"]["train"] for c in cells} == {"/tmp/unused/data/train/data.h5"}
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
    datasets = open_data(config, _data(tiny_run))
    data = training_data(datasets, [1], "dbat")
    assert data.unlabeled is not None and data.records[1]["rooms"] == [r for r in range(24) if r != 1]
    assert training_data(datasets, [1], "standard").unlabeled is None
    with pytest.raises(HypError, match="diversity_weight must be a finite number >= 0"):
        check_config(MontezumaClassifierConfig(diversity_weight=-1.0))


def test_cli_reads_grouped_room_steps() -> None:
    from hypcli.cli import format_room_steps, parse_room_steps

    assert parse_room_steps("1,2+6,0+4+10") == (1, (2, 6), (0, 4, 10))
    assert format_room_steps(PAPER_ROOM_STEPS) == "1,2+6,0+4+10,3+9,7+13+21,5+11+19,14+22"
    with pytest.raises(HypError, match="cannot read rooms '1,2\\+x'"):
        parse_room_steps("1,2+x")


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_killed_force_leaves_the_old_run_byte_identical(tiny_run: Path) -> None:
    """Last in the module: a SIGKILL during --force, while the new run trains beside the old
    one, leaves the old complete run as it was, and the next run clears what was left."""
    import signal

    from hypcli.experiments.stages.montezuma.classifier import read_experiment

    before = _tree(tiny_run)
    proc = subprocess.Popen([sys.executable, "-m", "hypcli", "montezuma-classifier", "--out", str(tiny_run),
                             "--seeds", "0", "--rooms", "1,0", "--epochs", "1", "--members", "2",
                             "--force", "--quiet"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 300
    while not list(tiny_run.parent.glob("run.tmp-*/cells/*/classifier")) and time.time() < deadline:
        assert proc.poll() is None, "the forced run ended before it was killed"
        time.sleep(0.2)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert _tree(tiny_run) == before
    assert len(read_experiment(tiny_run)) == 6
    run_montezuma_classifier(MontezumaClassifierConfig(out=tiny_run, **TINY))  # all done: a quick pass
    assert not list(tiny_run.parent.glob("run.tmp-*")) and _cells(tiny_run).keys() == {
        f"n{n}-{m}-s0" for n in (1, 2) for m in ("cnn", "standard", "divdis")}
