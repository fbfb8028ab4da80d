"""`hyp sweep` on a local Ray with 2 CPUs: same results as the cells run one by one, resume
after a kill, failures reported while the rest finish, and bad specs rejected in one line."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch

ray = pytest.importorskip("ray")

from hypcli.experiments.sweep.driver import run_sweep  # noqa: E402
from hypcli.experiments.sweep.execute import marker  # noqa: E402
from hypcli.experiments.sweep.live import LiveView  # noqa: E402
from hypcli.experiments.sweep.plan import plan  # noqa: E402
from hypcli.experiments.sweep.spec import load_spec, parse_spec  # noqa: E402
from hypcli.provenance import jsonable  # noqa: E402

REPO = Path(__file__).resolve().parents[2]

TINY = """
name: tiny
runs: {runs}
axes:
  seed: [0, 1]
stages:
  - name: data
    type: collect-minigrid
    over: [seed]
    key: "s{{seed}}"
    params: {{seeds: ["{{seed}}"], random_placements: 20, size: 6}}
  - name: cls
    type: train-classifiers
    over: [seed]
    key: "cnn-s{{seed}}"
    params:
      labeled: {{ref: data}}
      method: cnn
      seed: "{{seed}}"
      preset: minigrid-demo
      subgoal: CollectRedKey
      epochs: 3
"""


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray with 2 CPUs for every test here (its start is the slow part)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False, configure_logging=False)
    yield ray.get_runtime_context().gcs_address
    ray.shutdown()


def _spec_file(tmp: Path, runs: Path, text: str = TINY) -> Path:
    path = tmp / "spec.yaml"
    path.write_text(text.format(runs=runs))
    return path


@pytest.fixture(scope="module")
def one_by_one(tmp_path_factory: pytest.TempPathFactory) -> dict[int, Path]:
    """The four cells run by hand, one after another, with the stage functions themselves."""
    from hypcli.classifiers.config import resolve_config
    from hypcli.classifiers.train import load_training_data, train_classifiers
    from hypcli.data.collect_minigrid import MiniGridCollectConfig, collect_minigrid

    torch.set_num_threads(1)
    out = tmp_path_factory.mktemp("by-hand")
    runs = {}
    for seed in (0, 1):
        data = collect_minigrid(MiniGridCollectConfig(seeds=[seed], out=out / f"d{seed}.h5",
                                                      random_placements=20, size=6),
                                show_progress=False)
        domain, training = load_training_data([Path(data)], [], "CollectRedKey", "cnn")
        config = resolve_config(domain, "minigrid-demo", method="cnn", seed=seed, epochs=3, threads=1)
        runs[seed] = Path(train_classifiers(config, training, out / f"c{seed}",
                                            show_progress=False).path)
        runs[seed + 10] = Path(data)
    return runs


def _same_results(runs: Path, reference: dict[int, Path]) -> None:
    for seed in (0, 1):
        with h5py.File(runs / "data" / f"s{seed}" / "data.h5") as a, \
                h5py.File(reference[seed + 10]) as b:
            assert np.array_equal(a["observations"][:], b["observations"][:])
            assert np.array_equal(a["labels/CollectRedKey"][:], b["labels/CollectRedKey"][:])
        got = torch.load(runs / "cls" / f"cnn-s{seed}" / "model.pt", weights_only=True)
        want = torch.load(reference[seed] / "model.pt", weights_only=True)
        assert got["state_dict"].keys() == want["state_dict"].keys()
        for key, value in want["state_dict"].items():
            assert torch.equal(got["state_dict"][key], value), key


def test_tiny_sweep_matches_the_cells_run_one_by_one(local_ray, tmp_path, one_by_one) -> None:
    spec = load_spec(str(_spec_file(tmp_path, tmp_path / "runs")))
    outcome = run_sweep(spec, show_progress=False)
    assert sorted(outcome.status.values()) == ["done"] * 4
    _same_results(tmp_path / "runs", one_by_one)
    again = run_sweep(spec, show_progress=False)
    assert sorted(again.status.values()) == ["skipped"] * 4


def test_killed_sweep_resumes_without_rerunning_finished_cells(local_ray, tmp_path,
                                                               one_by_one) -> None:
    runs = tmp_path / "runs"
    path = _spec_file(tmp_path, runs)
    env = {**os.environ, "PYTHONPATH": f"{REPO}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    proc = subprocess.Popen([sys.executable, "-m", "hypcli", "sweep", str(path), "--quiet",
                             "--address", local_ray], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    markers = runs / ".sweep" / "cells"
    deadline = time.time() + 600  # a generous bound: on a loaded machine the start alone takes a minute
    while time.time() < deadline and proc.poll() is None and not list(markers.glob("*.done.json")):
        time.sleep(0.02)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = {p.name: p.read_text() for p in markers.glob("*.done.json")}
    assert 1 <= len(finished) < 4, finished.keys()
    mtimes = {p: p.stat().st_mtime_ns for p in runs.rglob("*") if p.is_file()
              and any(p.is_relative_to(runs / stage / key) for stage, key in
                      (n.split(".")[0].split("__") for n in finished))}
    outcome = run_sweep(load_spec(str(path)), show_progress=False)
    by_id = {c.id: outcome.status[c.index] for c in outcome.cells}
    for name in finished:
        cell_id = name.split(".")[0].replace("__", "/")
        assert by_id[cell_id] == "skipped"
        assert (markers / name).read_text() == finished[name]
    assert all(p.stat().st_mtime_ns == t for p, t in mtimes.items())
    assert sorted(by_id.values()).count("done") == 4 - len(finished)
    _same_results(runs, one_by_one)


DATA_ONLY = TINY.split("  - name: cls")[0]


def test_a_cell_another_folder_finished_is_copied_not_run(local_ray, tmp_path) -> None:
    """--reuse: the same config elsewhere is copied with a marker naming its source, then counts
    as this folder's own; another config runs."""
    def spec(name: str, text: str = DATA_ONLY):
        (tmp_path / name).mkdir()
        return load_spec(str(_spec_file(tmp_path / name, tmp_path / name / "runs", text)))

    first, again = spec("a"), spec("b")
    a, b = first.runs, again.runs
    run_sweep(first, show_progress=False)
    outcome = run_sweep(again, show_progress=False, reuse=[a])
    assert sorted(outcome.status.values()) == ["skipped"] * 2 and len(outcome.reused) == 2
    for seed in (0, 1):
        copy, source = b / "data" / f"s{seed}" / "data.h5", a / "data" / f"s{seed}" / "data.h5"
        assert copy.read_bytes() == source.read_bytes()
        done = json.loads(marker(b, f"data/s{seed}", "done").read_text())
        assert done["reused_from"] == str(source) and done["output"] == str(copy)
    assert not list(b.rglob("*reuse-tmp*"))
    outcome = run_sweep(again, show_progress=False)
    assert sorted(outcome.status.values()) == ["skipped"] * 2 and not outcome.reused
    other = run_sweep(spec("c", DATA_ONLY.replace("random_placements: 20", "random_placements: 19")),
                      show_progress=False, reuse=[a])
    assert sorted(other.status.values()) == ["done"] * 2 and not other.reused


def test_stage_runs_its_cells_and_their_inputs_and_leaves_the_rest(local_ray, tmp_path, monkeypatch,
                                                                    capsys) -> None:
    """--stage: the named stage's cells and what they read run; the others stay unrun, and a
    later sweep of the whole spec finds the finished ones current."""
    from cli_in_process import hyp

    from hypcli.experiments.sweep.plan import needed

    spec = load_spec(str(_spec_file(tmp_path, tmp_path / "runs")))
    cells = plan(spec)
    assert sorted(cells[i].id for i in needed(cells, ["cls"])) == ["cls/cnn-s0", "cls/cnn-s1", "data/s0", "data/s1"]
    outcome = run_sweep(spec, show_progress=False, stages=["data"])
    assert {c.id: outcome.status[c.index] for c in cells} == {
        "data/s0": "done", "data/s1": "done", "cls/cnn-s0": "left out", "cls/cnn-s1": "left out"}
    assert not (tmp_path / "runs" / "cls").exists()
    view = LiveView(outcome.cells, outcome.status, outcome.seconds, enabled=False).render()
    assert list(view.columns[0].cells) == ["data"] and "2 cells left out (--stage)" in view.caption
    code, text, _ = hyp(monkeypatch, capsys, "sweep", str(tmp_path / "spec.yaml"), "--dry-run")
    assert code == 0 and text.count("done") == 2 and text.count("to run") == 3  # two rows and the total
    code, _, err = hyp(monkeypatch, capsys, "sweep", str(tmp_path / "spec.yaml"), "--stage", "train", "--dry-run")
    assert code == 2 and err.count("\n") == 1 and "--stage train: the spec has no such stage (its stages: data, cls)" in err


def test_a_stage_left_out_counts_its_finished_cells_as_done(local_ray, tmp_path) -> None:
    """Two sweeps of one spec, each of one stage: the second's record calls the first's cells
    done before (skipped), not left out, so a page of it counts what the folder holds."""
    two = DATA_ONLY + DATA_ONLY.split("stages:")[1].replace("name: data", "name: more").replace(
        "random_placements: 20", "random_placements: 19")
    spec = load_spec(str(_spec_file(tmp_path, tmp_path / "runs", two)))
    run_sweep(spec, show_progress=False, stages=["data"])
    outcome = run_sweep(spec, show_progress=False, stages=["more"])
    assert {c.id: outcome.status[c.index] for c in outcome.cells} == {
        "data/s0": "skipped", "data/s1": "skipped", "more/s0": "done", "more/s1": "done"}


def test_reuse_takes_no_cell_with_inputs_and_names_a_folder_without_sweeps(tmp_path, monkeypatch,
                                                                           capsys) -> None:
    from cli_in_process import hyp

    from hypcli.experiments.sweep.reuse import match

    cells = plan(load_spec(str(_spec_file(tmp_path, tmp_path / "runs"))))
    same = [{"type": c.stage.type, "config": c.config, "output": c.output} for c in cells]
    assert [c.id for c in cells if match(c, tmp_path / "runs", same)] == ["data/s0", "data/s1"]
    code, _, err = hyp(monkeypatch, capsys, "sweep", str(tmp_path / "spec.yaml"), "--reuse",
                       str(tmp_path / "none"), "--dry-run")
    assert code == 2 and err.count("\n") == 1 and "no sweep has run there" in err


def test_a_failing_cell_is_retried_reported_and_the_rest_finish(local_ray, tmp_path) -> None:
    text = TINY[:TINY.index("  - name: cls")] + """  - name: unl
    type: collect-minigrid
    params: {{seeds: [2], unlabeled: true, random_placements: 0, size: 6}}
  - name: broken              # an unlabeled file as labeled data: fails when it runs
    type: train-classifiers
    params: {{labeled: {{ref: unl}}, method: cnn, preset: minigrid-demo, subgoal: CollectRedKey}}
  - name: after-broken
    type: eval-classifiers
    params: {{run: {{ref: broken}}, data: [{{ref: data, where: {{seed: 0}}}}]}}
"""
    runs = tmp_path / "runs"
    spec = load_spec(str(_spec_file(tmp_path, runs, text)))
    outcome = run_sweep(spec, show_progress=False)
    by_id = {c.id: c for c in outcome.cells}
    status = {cid: outcome.status[c.index] for cid, c in by_id.items()}
    assert status == {"data/s0": "done", "data/s1": "done", "unl": "done", "broken": "failed",
                      "after-broken": "blocked"}
    assert "is an unlabeled file" in outcome.errors[by_id["broken"].index]
    assert "broken" in outcome.errors[by_id["after-broken"].index]
    assert outcome.attempts["broken"] == 2  # retried once
    record = json.loads((runs / ".sweep" / "tiny.json").read_text())
    assert {c["id"]: c["status"] for c in record["cells"]}["broken"] == "failed"
    assert not marker(runs, "broken", "done").exists()


def test_plan_resolves_refs_templates_and_digests(tmp_path) -> None:
    spec = load_spec("doormultikey-demo", runs=tmp_path, overrides={"steps": 1234})
    cells = {c.id: c for c in plan(spec)}
    assert len([c for c in cells if c.startswith("agent/")]) == 24
    divdis = cells["agent/divdis-t6-s1"].config
    assert divdis["steps"] == 1234 and divdis["task_seed"] == 6 and divdis["seed"] == 1
    assert divdis["classifiers"] == str(tmp_path / "classifiers" / "divdis-s1")
    assert cells["agent/perfect-t4-s0"].config["classifiers"] is None
    assert cells["agent/flat-ppo-t4-s2"].config["options_dir"] is None
    assert "train-options" not in {c.stage.type for c in cells.values()}
    other = {c.id: c for c in plan(load_spec("doormultikey-demo", runs=tmp_path,
                                             overrides={"steps": 999}))}
    assert other["agent/cnn-t4-s0"].digest != cells["agent/cnn-t4-s0"].digest
    assert other["classifiers/cnn-s0"].digest == cells["classifiers/cnn-s0"].digest


def test_a_setting_at_its_neutral_value_leaves_the_digest_as_before_it_existed(tmp_path) -> None:
    """DQNConfig.epsilon_rewards came after cells had run: at 1 it must not make them stale
    (nor must any other setting of the agent or its DQN that came later, at its neutral value)."""
    from dataclasses import fields

    from hypcli.agent import AgentConfig
    from hypcli.experiments.sweep.plan import digest
    from hypcli.options import DQNConfig
    from hypcli.provenance import NEUTRAL

    def agent_cell(dqn: str) -> object:
        text = f"""
name: neutral
runs: {tmp_path}
stages:
  - name: agent
    type: run-agent
    params: {{method: perfect, task_seed: 3, steps: 1000{dqn}}}
"""
        return plan(parse_spec(text, "neutral.yaml"))[0]

    plain, one, ten = agent_cell(""), agent_cell(", dqn: {epsilon_rewards: 1}"), \
        agent_cell(", dqn: {epsilon_rewards: 10}")
    assert plain.config["dqn"]["epsilon_rewards"] == 1  # the record keeps every setting
    later = {f.name for f in fields(DQNConfig) if NEUTRAL in f.metadata}
    assert "epsilon_rewards" in later
    later_agent = {f.name for f in fields(AgentConfig) if NEUTRAL in f.metadata}
    before = {**{k: v for k, v in plain.config.items() if k not in later_agent},
              "dqn": {k: v for k, v in plain.config["dqn"].items() if k not in later}}
    assert plain.digest == one.digest == digest({"type": "run-agent", "config": before, "inputs": []})
    assert ten.digest != plain.digest


@pytest.mark.parametrize("edit, message", [
    (("type: collect-minigrid", "type: collect-moon"), "unknown stage type 'collect-moon'"),
    (("over: [seed]", "over: [room]"), "unknown axis 'room'"),
    (("random_placements: 20", "random_placement: 20"), "unknown parameter 'random_placement'"),
    (("labeled: {{ref: data}}", "labeled: {{ref: nothing}}"), "ref 'nothing' is not an earlier stage"),
    (("seed: \"{{seed}}\"", "seed: \"{{seed + x}}\""), "unknown name 'x'"),
])
def test_bad_specs_are_one_line_and_exit_2(tmp_path, monkeypatch, capsys, edit, message) -> None:
    from cli_in_process import hyp

    path = _spec_file(tmp_path, tmp_path / "runs", TINY.replace(*edit))
    code, _, stderr = hyp(monkeypatch, capsys, "sweep", path, "--dry-run")
    assert code == 2
    assert message in stderr and len(stderr.strip().splitlines()) == 1
    assert "Traceback" not in stderr


def test_every_packaged_spec_plans(tmp_path) -> None:
    from hypcli.experiments.sweep.spec import spec_names

    names = spec_names()
    assert {"doormultikey-demo", "doormultikey-small", "doormultikey-paper", "montezuma-fig2-demo",
            "montezuma-fig2-paper", "montezuma-fig34-demo", "montezuma-fig34-paper"} <= set(names)
    for name in names:
        cells = plan(load_spec(name, runs=tmp_path))
        assert cells[-1].stage.type == "report"
    paper = plan(load_spec("doormultikey-paper", runs=tmp_path))
    agents = [c for c in paper if c.stage.type == "run-agent"]
    assert len(agents) == 60 and {c.config["steps"] for c in agents} == {1_500_000}


def test_spec_text_errors(tmp_path) -> None:
    from hypcli.errors import HypError

    with pytest.raises(HypError, match="'runs'"):
        parse_spec("stages: [{name: a, type: report}]", "x.yaml")
    with pytest.raises(HypError, match="no variable 'steps'"):
        parse_spec("runs: r\nstages: [{name: a, type: report}]", "x.yaml", overrides={"steps": 1})


def test_a_killed_agent_cell_continues_from_its_checkpoint(tmp_path, monkeypatch) -> None:
    """The sweep's run-agent cell trains in its own folder: a cell killed after its first
    checkpoint keeps it there, and running the cell again continues from it and ends with the
    records of a cell that was never interrupted."""
    from hypcli.agent import hierarchical
    from hypcli.experiments.stages.table import STAGE_TYPES
    from hypcli.experiments.sweep.execute import execute_cell

    stage = STAGE_TYPES["run-agent"]
    params = {"method": "perfect", "task_seed": 3, "grid_size": 6, "steps": 1200, "timeout": 10,
              "max_episode_steps": 50, "checkpoint_every": 400,
              "dqn": {"replay_start_size": 100, "epsilon_decay_steps": 500}}

    def job(name: str) -> dict:
        folder = tmp_path / "runs" / "agent" / name
        return {"id": f"agent/{name}", "type": "run-agent", "folder": str(folder),
                "runs": str(tmp_path / "runs"), "digest": name, "cwd": str(tmp_path),
                "config": jsonable(stage.build(params, folder))}

    execute_cell(job("whole"), None)
    save = hierarchical.save_checkpoint

    def save_then_die(agent, folder):
        save(agent, folder)
        raise SystemExit("killed")

    monkeypatch.setattr(hierarchical, "save_checkpoint", save_then_die)
    with pytest.raises(SystemExit):
        execute_cell(job("killed"), None)
    monkeypatch.setattr(hierarchical, "save_checkpoint", save)
    killed, whole = tmp_path / "runs" / "agent" / "killed", tmp_path / "runs" / "agent" / "whole"
    assert json.loads((killed / "run.json").read_text())["status"] == "training"
    assert (killed / "checkpoint" / hierarchical.CHECKPOINT).is_file()
    loaded = []
    load = hierarchical.load_checkpoint
    monkeypatch.setattr(hierarchical, "load_checkpoint", lambda folder: loaded.append(folder) or load(folder))
    execute_cell(job("killed"), None)
    assert loaded == [killed]  # continued, not started over
    assert (killed / "records.json").read_text() == (whole / "records.json").read_text()
    assert stage.run(job("killed")["config"], killed) == killed  # complete: left as it is


def test_a_cell_never_replaces_a_run_the_sweep_did_not_start(tmp_path) -> None:
    """A complete run made by hand at a cell's folder is refused and left byte for byte; a
    folder the sweep itself started for the cell is cleared and redone."""
    from hypcli.errors import HypError
    from hypcli.experiments.sweep.execute import execute_cell

    runs = tmp_path / "runs"
    [cell] = [c for c in plan(load_spec(str(_spec_file(tmp_path, runs)))) if c.id == "data/s0"]
    job = {"id": cell.id, "type": cell.stage.type, "config": cell.config, "folder": str(cell.folder),
           "runs": str(runs), "digest": cell.digest, "cwd": str(tmp_path)}
    cell.folder.mkdir(parents=True)
    hand = {"stage": "run-agent", "status": "complete", "method": "flat-dqn"}
    (cell.folder / "run.json").write_text(json.dumps(hand))
    with pytest.raises(HypError, match="holds something this sweep did not start"):
        execute_cell(job, None)
    assert [p.name for p in cell.folder.iterdir()] == ["run.json"]
    assert json.loads((cell.folder / "run.json").read_text()) == hand
    assert not marker(runs, cell.id, "started").exists() and not marker(runs, cell.id, "done").exists()
    marker(runs, cell.id, "started").parent.mkdir(parents=True)
    marker(runs, cell.id, "started").write_text(json.dumps({"digest": "an older config"}))
    execute_cell(job, None)  # the sweep's own leftover: replaced
    assert (cell.folder / "data.h5").is_file() and not (cell.folder / "run.json").exists()
    assert json.loads(marker(runs, cell.id, "done").read_text())["digest"] == cell.digest
