"""The Montezuma policy experiment (Figures 3 and 4) on a tiny budget: outputs, resume, bad input."""

from __future__ import annotations

import csv
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hypcli.envs.ladders import termination_distance
from hypcli.errors import HypError
from hypcli.experiments.stages.montezuma import policy as montezuma_policy
from hypcli.experiments.stages.montezuma.commands import run_montezuma_policy
from hypcli.experiments.stages.montezuma.classifier import read_cells
from hypcli.experiments.stages.montezuma.config import POLICY_SCALES
from hypcli.experiments.stages.montezuma.policy import (OPTION_FORMAT, MontezumaPolicyConfig,
                                                        PolicyScale, summarize)

# 80 DQN steps (updates from step 32), 3 executions of at most 12 steps, two ladders:
# room 1's left ladder and 14 -> 22 (room 22 is never trained on: Figure 4's room).
TINY_SCALE = PolicyScale(steps=80, epsilon_decay_steps=100, replay_size=500, replay_start_size=32,
                         executions=3, max_episode_steps=12, arch="small", room_counts=None,
                         ladders=(0, 11), seeds=None)


@pytest.fixture(autouse=True)
def tiny_scale(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(POLICY_SCALES, "tiny", TINY_SCALE)


def _write(path: Path, record: dict) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(record))


@pytest.fixture(scope="module")
def classifier_experiment(tmp_path_factory: pytest.TempPathFactory, ladder_climb) -> Path:
    """A one-room classifier experiment folder in `hyp montezuma-classifier`'s layout, with
    cnn and divdis runs (small arch, 2 members, 1 epoch) on frames of a climb down room 1's
    left ladder."""
    from hypcli.classifiers import TrainingData, resolve_config, train_classifiers

    folder = tmp_path_factory.mktemp("mzc") / "run"
    obs, y = ladder_climb
    assert 0 < y.sum() < len(y)
    _write(folder / "run.json", {"format": "hypcli.experiments.montezuma_classifier",
                                 "schema_version": 4, "status": "complete", "config": {"rooms": [1]}})
    for method in ("cnn", "divdis"):
        cfg = resolve_config("montezuma", method=method, arch="small", epochs=1,
                             members=None if method == "cnn" else 2, subgoals=("ClimbDownLadder",))
        data = TrainingData(obs, y, ("ClimbDownLadder",), obs if method == "divdis" else None)
        cell = folder / "cells" / f"n1-{method}-s0"
        train_classifiers(cfg, data, cell / "classifier", show_progress=False)
        _write(cell / "run.json", {
            "format": "hypcli.experiments.montezuma_classifier.cell", "schema_version": 1,
            "status": "complete", "result": {
                "key": f"n1-{method}-s0", "method": method, "seed": 0, "n_rooms": 1, "rooms": [1],
                "best_member": 1 if method == "divdis" else 0, "classifier_run": "classifier"}})
    return folder


def _config(classifiers: Path, out: Path) -> MontezumaPolicyConfig:
    return MontezumaPolicyConfig(classifiers=classifiers, out=out, scale="tiny", show_progress=False)


@pytest.fixture(scope="module")
def tiny_run(classifier_experiment: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    POLICY_SCALES["tiny"] = TINY_SCALE  # module-scoped: the autouse monkeypatch is function-scoped
    try:
        return run_montezuma_policy(_config(classifier_experiment, tmp_path_factory.mktemp("mzp") / "run"))
    finally:
        del POLICY_SCALES["tiny"]


def test_tiny_run_writes_csv_json_and_figures(tiny_run: Path) -> None:
    rows = list(csv.DictReader((tiny_run / "results.csv").open()))
    assert sorted((r["method"], r["ladder"]) for r in rows) == [
        ("cnn", "0"), ("cnn", "11"), ("divdis", "0"), ("divdis", "11")]
    stops = list(csv.DictReader((tiny_run / "terminations.csv").open()))
    assert len(stops) == 4 * 3
    for stop in stops:
        expected = termination_distance(int(stop["room"]), int(stop["x"]), int(stop["y"]),
                                        int(stop["target_room"]))
        assert float(stop["distance"]) == expected.distance
        assert (stop["in_target_room"] == "True") == expected.in_target_room
        assert 1 <= int(stop["steps"]) <= 12
        assert not (stop["fired"] == "True" and stop["died"] == "True")
    cells = read_cells(tiny_run / "cells", OPTION_FORMAT)
    assert json.loads((tiny_run / "run.json").read_text())["provenance"]["git_commit"]
    assert all(c["settings"]["steps"] == 80 for c in cells)
    assert cells[0]["settings"]["dqn"]["epsilon_decay_steps"] == 100
    for cell in cells:
        assert cell["train_steps"] >= 80 and cell["dqn_updates"] > 0
        assert cell["target_room"] == (1 if cell["ladder"] == 0 else 22)
        assert cell["target_seen"] == (cell["ladder"] == 0)
    summary = {(e["method"], e["n_rooms"]): e for e in summarize(cells)}
    assert set(summary) == {("cnn", 1), ("divdis", 1)}
    for (method, _), entry in summary.items():
        own = [s for s in stops if s["method"] == method and s["fired"] == "True"]
        d = np.array([float(s["distance"]) for s in own])
        assert entry["terminations"] == len(own) and entry["executions"] == 6
        if np.isfinite(d).any():
            assert math.isclose(entry["mean_distance_mean"], d[np.isfinite(d)].mean())
        else:
            assert math.isnan(entry["mean_distance_mean"])
    for name in ("figure3.png", "figure4.png"):
        assert (tiny_run / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_distance_counts_only_the_options_own_terminations() -> None:
    def run(distance: float, fired: bool) -> dict:
        return {"distance": distance, "fired": fired, "in_target_room": True}

    rows = [{"method": "cnn", "seed": 0, "n_rooms": 1, "ladder": 0,
             "executions": [run(4.0, True), run(90.0, False), run(float("inf"), True)]},
            {"method": "cnn", "seed": 0, "n_rooms": 1, "ladder": 5,
             "executions": [run(8.0, True), run(60.0, False), run(70.0, False)]},
            {"method": "cnn", "seed": 1, "n_rooms": 1, "ladder": 0,
             "executions": [run(10.0, False)] * 3}]
    assert montezuma_policy.seed_distance(rows, "cnn", 0, 1) == 6.0
    assert math.isnan(montezuma_policy.seed_distance(rows, "cnn", 1, 1))
    [entry] = montezuma_policy.summarize(rows)
    assert entry["mean_distance_mean"] == 6.0 and entry["seeds"] == 2
    assert entry["seeds_with_terminations"] == 1
    assert entry["terminations"] == 3 and entry["executions"] == 9 and entry["unscored"] == 1
    assert math.isclose(entry["fired_fraction"], 3 / 9)


def test_resume_redoes_only_missing_cells_and_is_deterministic(tiny_run: Path,
                                                               classifier_experiment: Path) -> None:
    copy = tiny_run  # in place: the cells' configs name their folders, so a copy starts over
    lost = copy / "cells" / "n1-divdis-s0-L0"
    before = json.loads((lost / "run.json").read_text())["result"]
    shutil.rmtree(lost)
    stamps = {p: p.stat().st_mtime_ns for p in (copy / "cells").glob("*/run.json")}
    run_montezuma_policy(_config(classifier_experiment, copy))
    after = json.loads((lost / "run.json").read_text())["result"]
    assert after["executions"] == before["executions"]
    assert after["train_episodes"] == before["train_episodes"]
    assert len(stamps) == 3 and all(p.stat().st_mtime_ns == t for p, t in stamps.items())
    with pytest.raises(HypError, match="executions"):
        run_montezuma_policy(MontezumaPolicyConfig(classifiers=classifier_experiment, out=copy,
                                                   scale="tiny", executions=5, show_progress=False))


def test_classifier_run_of_the_wrong_domain_is_one_line(classifier_experiment: Path, tmp_path: Path,
                                                         monkeypatch, capsys) -> None:
    from cli_in_process import hyp

    from hypcli.classifiers import TrainingData, resolve_config, train_classifiers

    rng = np.random.default_rng(0)
    frames = rng.integers(0, 255, (8, 3, 84, 84), dtype=np.uint8)
    labels = np.array([[0], [1]] * 4, dtype=np.int8)
    minigrid = tmp_path / "minigrid-run"
    train_classifiers(resolve_config("minigrid", method="cnn", arch="small", epochs=1, patch_lookup=False),
                      TrainingData(frames, labels, ("CollectRedKey",)), minigrid, show_progress=False)
    # given directly as --classifiers
    code, _, stderr = hyp(monkeypatch, capsys, "montezuma-policy", "--classifiers", minigrid,
                          "--out", tmp_path / "p", "--quiet")
    assert code == 2 and "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "minigrid" in lines[0] and "montezuma-classifier" in lines[0], stderr
    # or as the run behind a cell of a classifier experiment
    copy = tmp_path / "mzc"
    shutil.copytree(classifier_experiment, copy)
    shutil.rmtree(copy / "cells" / "n1-cnn-s0" / "classifier")
    shutil.copytree(minigrid, copy / "cells" / "n1-cnn-s0" / "classifier")
    with pytest.raises(HypError) as info:
        run_montezuma_policy(_config(copy, tmp_path / "q"))
    message = str(info.value)
    assert "minigrid" in message and "montezuma" in message and "\n" not in message
    assert not (tmp_path / "q").exists()


def test_a_damaged_classifier_is_refused_before_anything_is_written(classifier_experiment: Path,
                                                                     tmp_path: Path, monkeypatch,
                                                                     capsys) -> None:
    from cli_in_process import hyp

    copy = tmp_path / "mzc"
    shutil.copytree(classifier_experiment, copy)
    (copy / "cells" / "n1-divdis-s0" / "classifier" / "model.pt").write_bytes(b"not a model")
    code, _, stderr = hyp(monkeypatch, capsys, "montezuma-policy", "--classifiers", copy,
                          "--out", tmp_path / "p", "--seeds", "0", "--quiet")
    assert code == 2 and "Traceback" not in stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "model.pt" in lines[0] or "damaged" in lines[0], stderr
    assert not (tmp_path / "p").exists()


def test_bad_input_is_one_line(classifier_experiment: Path, tmp_path: Path) -> None:
    cases = [(dict(ladders=(99,)), "unknown ladder 99"),
             (dict(seeds=(5,)), "no finished cell for cnn, seed 5"),
             (dict(figure4_ladder=3), "figure 4 ladder 3 is not one of this run's ladders (0, 11)"),
             (dict(scale="huge"), "unknown scale 'huge'"),
             (dict(methods=("jepa",)), "unknown method 'jepa'"),
             (dict(methods=("dbat",)), "no finished cell for dbat, seed 0"),
             (dict(classifiers=tmp_path), "not a `hyp montezuma-classifier` run folder")]
    for overrides, words in cases:
        config = _config(classifier_experiment, tmp_path / "out")
        for key, value in overrides.items():
            setattr(config, key, value)
        with pytest.raises(HypError) as info:
            run_montezuma_policy(config)
        assert words in str(info.value) and "\n" not in str(info.value), (overrides, info.value)
    assert not (tmp_path / "out").exists()


def test_a_dbat_classifier_cell_becomes_an_option_with_its_weight(classifier_experiment: Path,
                                                                   ladder_climb, tmp_path: Path) -> None:
    """D-BAT at diversity weight 1 (the diversity study's winner) is a method like the others:
    its cell's best member terminates the option, and the option records the weight."""
    from hypcli.classifiers import TrainingData, resolve_config, train_classifiers

    copy = tmp_path / "mzc"
    shutil.copytree(classifier_experiment, copy)
    obs, y = ladder_climb
    cell = copy / "cells" / "n1-dbat-s0"
    train_classifiers(resolve_config("montezuma", method="dbat", arch="small", epochs=1, members=2,
                                     diversity_weight=1.0, subgoals=("ClimbDownLadder",)),
                      TrainingData(obs, y, ("ClimbDownLadder",), obs), cell / "classifier",
                      show_progress=False)
    _write(cell / "run.json", {
        "format": "hypcli.experiments.montezuma_classifier.cell", "schema_version": 1,
        "status": "complete", "result": {
            "key": "n1-dbat-s0", "method": "dbat", "seed": 0, "n_rooms": 1, "rooms": [1],
            "best_member": 1, "classifier_run": "classifier"}})
    config = _config(copy, tmp_path / "run")
    config.methods, config.ladders = ("dbat",), (0,)
    run = run_montezuma_policy(config)
    [row] = csv.DictReader((run / "results.csv").open())
    assert (row["method"], row["setting"], row["member"]) == ("dbat", "dbat, weight 1", "1")
    [option] = read_cells(run / "cells", OPTION_FORMAT)
    assert option["diversity_weight"] == 1.0 and option["marginal_weight"] is None
    assert [(e["method"], e["executions"]) for e in summarize([option])] == [("dbat", 3)]
    assert (run / "figure3.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_dbat_figure3_spec_plans_dbat_beside_the_papers_setting(tmp_path: Path) -> None:
    """montezuma-fig3-dbat: 5 seeds of D-BAT at weight 1 and of cnn and divdis at the paper's
    weights, one dataset of each kind shared by every classifier, and a cost for every cell."""
    from hypcli.classifiers import resolve_config
    from hypcli.experiments.sweep.plan import plan
    from hypcli.experiments.sweep.spec import load_spec

    cells = plan(load_spec("montezuma-fig3-dbat", runs=tmp_path))
    stage = {s: [c for c in cells if c.stage.name == s] for s in {c.stage.name for c in cells}}
    assert {s: len(v) for s, v in stage.items()} == {"data": 3, "classifiers": 30, "dbat": 15,
                                                     "policy": 90, "dbat-policy": 45, "report": 1}
    dbat = {c.config["methods"][0]: c.config["diversity_weight"] for c in stage["dbat"]}
    assert dbat == {"dbat": 1.0}
    paper = {(c.config["methods"][0], c.config["diversity_weight"], c.config["marginal_weight"])
             for c in stage["classifiers"]}
    assert paper == {("cnn", None, None), ("divdis", None, None)}  # the preset's weights:
    preset = resolve_config("montezuma")
    assert (preset.diversity_weight, preset.marginal_weight) == (3e-4, 0.0)  # the paper's
    datasets = {p for c in stage["classifiers"] + stage["dbat"] for p in c.config["data"].values()}
    assert datasets == {str(tmp_path / "data" / d / "data.h5") for d in ("train", "eval", "unlabeled")}
    sources = {c.config["classifiers"] for c in stage["dbat-policy"]}
    assert sources == {str(tmp_path / "dbat" / c.key) for c in stage["dbat"]}
    assert {c.config["seeds"] is None for c in stage["dbat-policy"]} == {True}
    assert {c.key.split("-s")[1][0] for c in stage["dbat"]} == set("01234")
    assert all(c.estimate > 0 for c in cells)


def test_figure4_shows_a_ladder_whose_base_room_was_never_trained_on() -> None:
    rows = [{"ladder": 11, "rooms": [1]}, {"ladder": 0, "rooms": [1]}]
    assert montezuma_policy.figure4_ladder(rows) == 11
    assert montezuma_policy.figure4_ladder(rows[1:]) == 0
    assert montezuma_policy.figure4_ladder(rows, chosen=0) == 0


def test_scales_follow_the_paper() -> None:
    paper = POLICY_SCALES["paper"]
    assert paper.steps == 300_000 and paper.epsilon_decay_steps == 400_000
    assert paper.executions == 100 and paper.ladders is None and paper.room_counts is None
    demo = POLICY_SCALES["demo"]
    assert demo.epsilon_decay_steps * 3 == pytest.approx(demo.steps * 4, abs=3)
    assert montezuma_policy.MontezumaPolicyConfig(scale="paper").dqn().epsilon_decay_steps == 400_000


def _tree(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_killed_force_leaves_the_old_run_byte_identical(tiny_run: Path, classifier_experiment: Path) -> None:
    """A SIGKILL during --force, once the new run's first option cell started beside the old
    run, leaves the old complete run as it was."""
    import signal
    import time

    before = _tree(tiny_run)
    proc = subprocess.Popen([sys.executable, "-m", "hypcli", "montezuma-policy", "--classifiers",
                             str(classifier_experiment), "--out", str(tiny_run), "--scale", "paper",
                             "--steps", "400", "--executions", "2", "--force", "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 600  # generous: a loaded machine takes a minute to start it
    while not list(tiny_run.parent.glob("run.tmp-*/.sweep/cells/*.started.json")) \
            and time.time() < deadline:
        assert proc.poll() is None, "the forced run ended before it was killed"
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert _tree(tiny_run) == before
    assert len(read_cells(tiny_run / "cells", OPTION_FORMAT)) == 4
    # a --force that finishes replaces the run, and the new run resumes in place: nothing redone
    forced = _config(classifier_experiment, tiny_run)
    forced.force = True
    run_montezuma_policy(forced)
    assert not list(tiny_run.parent.glob("run.tmp-*"))
    stamps = {p: p.stat().st_mtime_ns for p in (tiny_run / "cells").glob("*/run.json")}
    assert len(stamps) == 4
    run_montezuma_policy(_config(classifier_experiment, tiny_run))
    assert all(p.stat().st_mtime_ns == t for p, t in stamps.items())
