"""The hostile-user probes of issues 12 and 28, kept as tests: bad input gets one line on stderr,
a non-zero exit and no traceback, and is refused before any work; a bad setting gets the same
line from the CLI as from a spec cell; plus the focused checks of locking, stale temporary
files, --force replacement, resuming and diverging training."""

from __future__ import annotations

import json
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from hypcli.agent import AgentConfig, run_agent
from hypcli.classifiers.config import resolve_config
from hypcli.classifiers.train import load_training_data, train_classifiers
from hypcli.errors import HypError
from hypcli.options import DQNConfig
from hypcli.options.train import TrainOptionsConfig, run_train_options
sys.path.insert(0, str(Path(__file__).parent))
from cli_in_process import hyp  # noqa: E402




def tiny_classifier_run(labeled: Path, out: Path, **overrides) -> Path:
    """A one-epoch cnn run on GoToGoal with the small network: seconds on a CPU."""
    domain, data = load_training_data([labeled], [], "GoToGoal", "cnn")
    config = resolve_config(domain, None, method="cnn", seed=0, arch="small", epochs=1,
                            **overrides)
    train_classifiers(config, data, out, show_progress=False, force=True)
    return out


def tiny_agent(out: Path, steps: int = 120) -> Path:
    return run_agent(AgentConfig(method="perfect", out=out, steps=steps, timeout=10,
                                 max_episode_steps=40, dqn=DQNConfig(replay_start_size=50)),
                     show_progress=False)


TINY_AGENT = ["--timeout", "10", "--max-episode-steps", "40", "--replay-start-size", "50"]
"""The settings of `tiny_agent` that differ from the defaults, as run-agent options."""


def copy_dataset(source: Path, dest: Path, change) -> Path:
    """A copy of an HDF5 dataset with `change(h5py.File)` applied."""
    import h5py

    shutil.copy(source, dest)
    with h5py.File(dest, "a") as f:
        change(f)
    return dest


def emptied(f) -> None:
    """Every array cut to 0 rows; marked unlabeled."""
    import h5py

    arrays: list[str] = []
    f.visititems(lambda name, obj: arrays.append(name) if isinstance(obj, h5py.Dataset) else None)
    for name in arrays:
        data = f[name][:0]
        del f[name]
        f.create_dataset(name, data=data)
    f.attrs["role"] = "unlabeled"


@pytest.fixture(scope="module")
def probe(minigrid_labeled: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The files the probe's commands point at; made once, never changed by the cases."""
    root = tmp_path_factory.mktemp("probe")
    paths = {"labeled": minigrid_labeled, "file": root / "plain.txt", "dir": root / "folder",
             "run": tiny_classifier_run(minigrid_labeled, root / "run"),
             "agents": root / "agents"}
    paths["file"].write_text("not a folder\n")
    paths["dir"].mkdir()
    paths["badmodel"] = Path(shutil.copytree(paths["run"], root / "badmodel"))
    (paths["badmodel"] / "model.pt").write_text("not a model\n")
    paths["badckpt"] = Path(shutil.copytree(paths["run"], root / "badckpt"))
    (paths["badckpt"] / "checkpoints" / "last.pt").write_text("not a checkpoint\n")
    agent = tiny_agent(paths["agents"] / "perfect")
    for name, damage in (("norun", lambda p: (p / "run.json").unlink()),
                         ("badsnapshot", lambda p: (p / "checkpoint" / "agent.zip").write_text("garbage"))):
        paths[name] = Path(shutil.copytree(agent, root / name))
        damage(paths[name])
    badplot = root / "badplot" / "perfect"
    shutil.copytree(agent, badplot)
    (badplot / "records.json").write_text("[1, 2")
    paths["badplot"] = badplot.parent
    import h5py

    paths["groupobs"] = Path(shutil.copy(minigrid_labeled, root / "groupobs.h5"))
    with h5py.File(paths["groupobs"], "a") as f:
        del f["observations"]
        f.create_group("observations")
    for name, change in (("noseeds", lambda f: f.attrs.__delitem__("seeds")),
                         ("noid", lambda f: f.attrs.__delitem__("dataset_id")),
                         ("floatseed", lambda f: f.attrs.__setitem__("seeds", [1.5])),
                         ("empty", emptied)):
        paths[name] = copy_dataset(minigrid_labeled, root / f"{name}.h5", change)
    paths["badk"] = Path(shutil.copytree(paths["run"], root / "badk"))
    record = json.loads((paths["badk"] / "run.json").read_text())
    (paths["badk"] / "run.json").write_text(json.dumps({**record, "k": "three"}))
    nanplot = root / "nanplot" / "perfect"
    shutil.copytree(agent, nanplot)
    records = json.loads((nanplot / "records.json").read_text())
    records["episodes"][0][1] = float("nan")
    (nanplot / "records.json").write_text(json.dumps(records))
    paths["nanplot"] = nanplot.parent
    paths["options50"] = run_train_options(TrainOptionsConfig(
        out=root / "options50", steps=40, timeout=50, eval_episodes=1,
        dqn=DQNConfig(replay_start_size=50)), show_progress=False)
    return paths


CLASSIFY = ["train-classifiers", "--labeled", "{labeled}", "--method", "cnn", "--subgoal",
            "GoToGoal", "--arch", "small", "--epochs", "1", "--quiet"]
AGENT = ["run-agent", "--method", "perfect", "--steps", "100000", "--quiet"]
RESUME = [*AGENT, *TINY_AGENT, "--resume", "--out", "{agents}/perfect"]
CASES = [
    # corrupt model files, through the one guarded loader
    (["eval-classifiers", "{badmodel}", "--data", "{labeled}"], 2, "model.pt: damaged or not"),
    (["train-options", "--classifiers", "{badmodel}", "--out", "{tmp}/o", "--quiet"], 2,
     "model.pt: damaged or not"),
    (["run-agent", "--method", "cnn", "--classifiers", "{badmodel}", "--out", "{tmp}/a"], 2,
     "model.pt: damaged or not"),
    (["train-classifiers", "--resume", "--out", "{badckpt}", "--epochs", "2", "--quiet"], 2,
     "last.pt: damaged or not"),
    ([*AGENT, *TINY_AGENT, "--resume", "--out", "{badsnapshot}"], 2,
     "damaged or not a `hyp run-agent` checkpoint"),
    # unusable output paths, refused before any work
    (["collect", "minigrid", "--out", "{file}/x.h5", "--quiet"], 2, "is a file, not a folder"),
    (["collect", "montezuma", "--out", "{file}/x.h5", "--quiet"], 2, "is a file, not a folder"),
    (["inspect", "{labeled}", "--montage", "{file}/m.png"], 2, "is a file, not a folder"),
    (["eval-classifiers", "{run}", "--data", "{labeled}", "--json", "{file}/e.json"], 2,
     "is a file, not a folder"),
    (["saliency", "{run}", "--data", "{labeled}", "--out", "{file}/s"], 2, "is a file, not a folder"),
    ([*CLASSIFY, "--out", "{file}/r"], 2, "is a file, not a folder"),
    (["train-options", "--out", "{file}/o", "--quiet"], 2, "is a file, not a folder"),
    ([*AGENT, "--out", "{file}/a"], 2, "is a file, not a folder"),
    (["plot", "{agents}", "--out", "{file}/f"], 2, "is a file, not a folder"),
    (["montezuma-classifier", "--out", "{file}/m", "--quiet"], 2, "is a file, not a folder"),
    (["collect", "minigrid", "--out", "{dir}", "--force", "--quiet"], 2, "is a directory"),
    (["collect", "minigrid", "--out", "/proc/hyp-probe/x.h5", "--quiet"], 2,
     "cannot create files in /proc"),
    ([*AGENT, "--out", "/proc/hyp-probe/a"], 2, "cannot create files in /proc"),
    # numbers: non-finite floats, seeds out of range
    ([*CLASSIFY, "--out", "{tmp}/r", "--lr", "nan"], 2, "lr must be a finite number > 0, not nan"),
    ([*CLASSIFY, "--out", "{tmp}/r", "--lr", "inf"], 2, "lr must be a finite number > 0, not inf"),
    ([*CLASSIFY, "--out", "{tmp}/r", "--diversity-weight", "nan"], 2, "must be a finite number"),
    ([*CLASSIFY, "--out", "{tmp}/r", "--l2", "inf"], 2, "l2 must be a finite number >= 0"),
    (["eval-classifiers", "{run}", "--data", "{labeled}", "--threshold", "nan"], 2,
     "threshold must be a finite number in (0, 1), not nan"),
    (["saliency", "{run}", "--data", "{labeled}", "--smooth", "inf"], 2, "not a finite number"),
    (["train-options", "--out", "{tmp}/o", "--chain-starts", "nan"], 2, "must be a finite number"),
    (["collect", "minigrid", "--seeds", "99999999999", "--out", "{tmp}/x.h5"], 2, "too large"),
    ([*AGENT, "--out", "{tmp}/a", "--seed", "99999999999"], 2,
     "seed must be an integer in [0, 2147483647], not 99999999999"),
    ([*AGENT, "--out", "{tmp}/a", "--task-seed", "99999999999"], 2, "task_seed must be an integer"),
    (["collect", "minigrid", "--rng-seed", "-3", "--out", "{tmp}/x.h5"], 2,
     "rng_seed must be an integer in [0, 2147483647], not -3"),
    # seed lists
    (["collect", "minigrid", "--seeds", "0,0", "--out", "{tmp}/x.h5"], 2, "0 is given more than once"),
    (["collect", "minigrid", "--seeds", "1-3,2", "--out", "{tmp}/x.h5"], 2, "2 is given more than once"),
    (["collect", "minigrid", "--seeds", "5-2", "--out", "{tmp}/x.h5"], 2, "the range 5-2 is reversed"),
    (["collect", "minigrid", "--seeds", "-3", "--out", "{tmp}/x.h5"], 2, "non-negative"),
    (["collect", "montezuma", "--rooms", "1,1", "--out", "{tmp}/x.h5"], 2, "rooms '1,1'"),
    # unguarded JSON
    ([*AGENT, "--resume", "--out", "{norun}"], 2, "run.json: no such file"),
    (["plot", "{badplot}", "--out", "{tmp}/f"], 2, "records.json: damaged or not"),
    # resume that would do nothing
    ([*RESUME, "--steps", "100"], 2, "has taken 120 steps already"),
    # datasets
    (["inspect", "{groupobs}"], 2, "'observations' is not an array"),
    (["inspect", "{dir}"], 2, "is a directory, not a dataset file"),
    ([*CLASSIFY, "--labeled", "{dir}", "--out", "{tmp}/r"], 2, "is a directory, not a dataset file"),
    # figure names
    (["plot", "{agents}", "--out", "{tmp}/f", "--subgoal", "Fly"], 2, "unknown subgoal 'Fly'"),
    (["plot", "{agents}", "--out", "{tmp}/f", "--method", "foo"], 2, "unknown method 'foo'"),
    # issue 28: datasets without their attributes, empty ones
    (["inspect", "{noseeds}"], 2, "attribute 'seeds' is missing"),
    (["inspect", "{noid}"], 2, "attribute 'dataset_id' is missing"),
    (["inspect", "{floatseed}"], 2, "attribute 'seeds' must hold integers"),
    ([*CLASSIFY, "--method", "divdis", "--unlabeled", "{empty}", "--out", "{tmp}/r"], 2,
     "empty.h5: holds no states"),
    (["eval-classifiers", "{run}", "--data", "{empty}"], 2, "empty.h5: holds no states"),
    # ensembles that cannot fit, damaged records
    ([*CLASSIFY, "--method", "standard", "--members", "1000000", "--out", "{tmp}/r"], 2,
     "1,000,000 members (1,000,000 x 1 subgoals) of the small network need at least"),
    (["eval-classifiers", "{badk}", "--data", "{labeled}"], 2,
     "run.json says k 'three' but config.yaml says 1"),
    (["plot", "{nanplot}", "--out", "{tmp}/f"], 2, "the records hold a non-finite reward"),
    # outputs of report and sweep
    (["report", "{agents}", "--out", "/proc/hyp-probe/r"], 2, "cannot create files in /proc"),
    (["report", "{agents}", "--out", "{file}"], 2, "is a file; name a folder"),
    (["sweep", "doormultikey-demo", "--runs", "{file}", "--dry-run"], 2, "is a file; name a folder"),
    (["sweep", "doormultikey-demo", "--runs", "{file}"], 2, "is a file; name a folder"),
    # resume with other settings, options trained at another timeout
    ([*RESUME, "--seed", "1"], 2, "was started with seed 0, not 1"),
    ([*RESUME, "--timeout", "20"], 2, "was started with timeout 10, not 20"),
    ([*RESUME, "--exploration", "uniform"], 2,
     "was started with dqn.exploration 'frontier', not 'uniform'"),
    ([*RESUME, "--no-mask"], 2, "was started with mask True, not False"),
    ([*AGENT, "--options", "{options50}", "--out", "{tmp}/a"], 2,
     "were trained with timeout 50, not 10; pass --timeout 50"),
    # settings that were ignored
    ([*CLASSIFY, "--subgoal", "", "--out", "{tmp}/r"], 2, "no subgoal given"),
    (["train-options", "--subgoals", "", "--out", "{tmp}/o"], 2, "unknown subgoal ''"),
    ([*AGENT, "--classifiers", "{run}", "--out", "{tmp}/a"], 2,
     "perfect uses the ground-truth subgoals: drop --classifiers"),
    (["run-agent", "--method", "flat-dqn", "--classifiers", "{run}", "--out", "{tmp}/a"], 2,
     "flat-dqn uses primitive actions: drop --classifiers"),
]


@pytest.mark.parametrize("argv, code, words", CASES, ids=[" ".join(c[0]) for c in CASES])
def test_probe(argv: list[str], code: int, words: str, probe: dict[str, Path], tmp_path: Path,
               monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    monkeypatch.chdir(tmp_path)
    args = [a.format(tmp=tmp_path, **probe) for a in argv]
    got, _, stderr = hyp(monkeypatch, capsys, *args)
    assert "Traceback" not in stderr, stderr
    assert got == code, stderr
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "refused before writing anything"


HOLD = ("import sys, time; from hypcli.atomic import locked\n"
        "with locked(sys.argv[1]):\n    print('held', flush=True); time.sleep(60)\n")


def test_second_writer_of_an_output_refuses(tmp_path: Path, monkeypatch, capsys) -> None:
    out = tmp_path / "d.h5"
    holder = subprocess.Popen([sys.executable, "-c", HOLD, str(out)], stdout=subprocess.PIPE,
                              text=True)
    try:
        assert holder.stdout is not None and holder.stdout.readline().strip() == "held"
        code, stdout, stderr = hyp(monkeypatch, capsys, "collect", "minigrid", "--out", out,
                                   "--random-placements", "0", "--quiet")
        assert code == 2 and f"being written by another process (pid {holder.pid})" in stderr
        assert "wrote" not in stdout and not out.exists()
    finally:
        holder.kill()
        holder.wait()
    code, stdout, _ = hyp(monkeypatch, capsys, "collect", "minigrid", "--out", out,
                          "--random-placements", "0", "--quiet")
    assert code == 0 and "wrote" in stdout


def test_killed_collection_temp_is_removed_by_the_next_write(tmp_path: Path, monkeypatch,
                                                             capsys) -> None:
    """SIGKILL while the file is being written: no final file, only a temp one, which the next
    write to that path removes (SIGINT, which cleans up itself: tests/test_cli.py)."""
    out = tmp_path / "big.h5"
    proc = subprocess.Popen([sys.executable, "-m", "hypcli", "collect", "minigrid", "--seeds",
                             "0-9", "--random-placements", "3000", "--out", str(out), "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 600  # generous: a loaded machine takes a minute to start it
    while time.time() < deadline and proc.poll() is None and not list(tmp_path.glob("big.h5.tmp-*")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert proc.returncode == -signal.SIGKILL and not out.exists()
    assert list(tmp_path.glob("big.h5.tmp-*")), "the kill left a temp file behind"
    code, _, stderr = hyp(monkeypatch, capsys, "collect", "minigrid", "--out", out,
                          "--random-placements", "0", "--quiet")
    assert code == 0, stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["big.h5"]


def test_force_keeps_the_old_classifier_run_until_the_new_one_is_complete(
        minigrid_labeled: Path, tmp_path: Path) -> None:
    from hypcli.classifiers import load_classifier_run

    out = tiny_classifier_run(minigrid_labeled, tmp_path / "run")
    before = (out / "model.pt").read_bytes()
    domain, data = load_training_data([minigrid_labeled], [], "GoToGoal", "cnn")
    config = resolve_config(domain, None, method="cnn", seed=1, arch="small", epochs=2)

    def killed(advance: int, info: str = "") -> None:
        assert (out / "model.pt").read_bytes() == before, "the old run is untouched meanwhile"
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        train_classifiers(config, data, out, force=True, show_progress=False, progress=killed)
    assert (out / "model.pt").read_bytes() == before
    assert load_classifier_run(out).config.seed == 0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"], "the staged run is gone"
    train_classifiers(config, data, out, force=True, show_progress=False)
    assert load_classifier_run(out).config.seed == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_force_keeps_the_old_agent_run_until_the_new_one_is_complete(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from hypcli.agent import hierarchical

    out = tiny_agent(tmp_path / "agent")
    before = (out / "run.json").read_text()

    def killed(self, total_steps: int, show_progress: bool = True, **checkpointing) -> None:
        raise KeyboardInterrupt

    with monkeypatch.context() as patch:
        patch.setattr(hierarchical.HierarchicalAgent, "train", killed)
        with pytest.raises(KeyboardInterrupt):
            run_agent(AgentConfig(method="perfect", out=out, steps=80, force=True),
                      show_progress=False)
    assert (out / "run.json").read_text() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["agent"]
    other = tmp_path / "other"
    other.mkdir()
    (other / "notes.txt").write_text("mine")
    with pytest.raises(HypError, match="not a `hyp run-agent` output"):
        run_agent(AgentConfig(method="perfect", out=other, steps=80, force=True),
                  show_progress=False)
    assert (other / "notes.txt").read_text() == "mine"


def test_diverging_training_stops_and_is_not_complete(minigrid_labeled: Path, tmp_path: Path,
                                                      monkeypatch, capsys) -> None:
    out = tmp_path / "run"
    code, _, stderr = hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                          "--method", "cnn", "--subgoal", "GoToGoal", "--arch", "small",
                          "--epochs", "1", "--lr", "1e30", "--out", out, "--quiet")
    assert code == 2 and "training diverged: the loss is" in stderr, stderr
    assert json.loads((out / "run.json").read_text())["status"] == "training"
    assert not (out / "model.pt").exists()
    code, _, stderr = hyp(monkeypatch, capsys, "eval-classifiers", out, "--data", minigrid_labeled)
    assert code == 2 and "training has not finished" in stderr


def test_model_with_non_finite_weights_is_refused(probe: dict[str, Path], tmp_path: Path) -> None:
    from hypcli.classifiers import load_classifier_run

    run = Path(shutil.copytree(probe["run"], tmp_path / "nan"))
    obj = torch.load(run / "model.pt", weights_only=True)
    next(iter(obj["state_dict"].values())).fill_(float("nan"))
    torch.save(obj, run / "model.pt")
    with pytest.raises(HypError, match="non-finite weights"):
        load_classifier_run(run)


MZC_CELL = {"train": "{tmp}/train.h5", "eval": "{tmp}/eval.h5", "method": "cnn"}
"""A Montezuma classifier cell's datasets (the settings are refused before they are read)."""
MZP_CELL = {"classifier": "{tmp}/classifier-cell", "ladder": 0}
"""A Montezuma option cell's classifier cell and ladder (likewise never read)."""

BAD_SETTINGS = [
    # (CLI arguments, or None where no option stands for the setting; a spec stage, or None
    # where no stage type runs the command; the line)
    (["eval-classifiers", "{run}", "--data", "{labeled}", "--threshold", "7"],
     {"type": "eval-classifiers", "params": {"run": "{run}", "data": ["{labeled}"], "threshold": 7}},
     "threshold must be a finite number in (0, 1), not 7.0"),
    ([*AGENT, "--out", "{tmp}/a", "--count-bonus", "nan"],
     {"type": "run-agent", "params": {"method": "perfect", "dqn": {"count_bonus": float("nan")}}},
     "count_bonus must be a finite number >= 0, not nan"),
    (None, {"type": "run-agent", "params": {"method": "perfect", "dqn": {"gamma": 5}}},
     "gamma must be a finite number in [0, 1], not 5.0"),
    (None, {"type": "run-agent", "params": {"method": "perfect", "ppo": {"gamma": 5}}},
     "gamma must be a finite number in [0, 1], not 5.0"),
    ([*CLASSIFY, "--out", "{tmp}/r", "--lr", "inf"],
     {"type": "train-classifiers", "params": {"labeled": "{labeled}", "domain": "minigrid",
                                              "method": "cnn", "lr": float("inf")}},
     "lr must be a finite number > 0, not inf"),
    (None, {"type": "run-agent", "params": {"method": "perfect", "dqn": {"epsilon_end": 7}}},
     "epsilon_end must be a finite number in [0, 1], not 7.0"),
    ([*AGENT, "--out", "{tmp}/a", "--steps", "0"],
     {"type": "run-agent", "params": {"method": "perfect", "steps": 0}},
     "steps must be an integer >= 1, not 0"),
    ([*AGENT, "--out", "{tmp}/a", "--epsilon-decay-steps", "0"],
     {"type": "run-agent", "params": {"method": "perfect", "dqn": {"epsilon_decay_steps": 0}}},
     "epsilon_decay_steps must be an integer >= 1, not 0"),
    ([*AGENT, "--out", "{tmp}/a", "--task-seed", "-1"],
     {"type": "run-agent", "params": {"method": "perfect", "task_seed": -1}},
     "task_seed must be an integer in [0, 2147483647], not -1"),
    ([*AGENT, "--out", "{tmp}/a", "--method", "cnn"],
     {"type": "run-agent", "params": {"method": "cnn"}},
     "method cnn needs --classifiers (a classifier run)"),
    ([*AGENT, "--out", "{tmp}/a", "--target-update-interval", "10"],
     {"type": "run-agent", "params": {"method": "perfect", "dqn": {"target_update_interval": 10}}},
     "target update interval 10 must be a multiple of the update interval 4 (pfrl requires it)"),
    (["train-options", "--out", "{tmp}/o", "--chain-starts", "2"],
     {"type": "train-options", "params": {"chain_starts": 2}},
     "chain_starts must be a finite number in [0, 1], not 2.0"),
    (["train-options", "--out", "{tmp}/o", "--timeout", "0"],
     {"type": "train-options", "params": {"timeout": 0}}, "timeout must be an integer >= 1, not 0"),
    ([*CLASSIFY, "--out", "{tmp}/r", "--members", "0"],
     {"type": "train-classifiers", "params": {"labeled": "{labeled}", "domain": "minigrid",
                                              "method": "cnn", "members": 0}},
     "members must be an integer >= 1, not 0"),
    ([*CLASSIFY, "--out", "{tmp}/r", "--method", "standard", "--members", "1"],
     {"type": "train-classifiers", "params": {"labeled": "{labeled}", "domain": "minigrid",
                                              "method": "standard", "members": 1}},
     "method standard needs at least 2 members (use cnn for one)"),
    (["collect", "minigrid", "--out", "{tmp}/x.h5", "--random-placements", "-1"],
     {"type": "collect-minigrid", "params": {"random_placements": -1}},
     "random_placements must be an integer >= 0, not -1"),
    (["collect", "montezuma", "--out", "{tmp}/x.h5", "--offset", "-2"],
     None, "offset must be an integer >= 0, not -2"),
    (["montezuma-classifier", "--out", "{tmp}/m", "--epochs", "0"],
     {"type": "montezuma-classifier", "params": {**MZC_CELL, "epochs": 0}},
     "epochs must be an integer >= 1, not 0"),
    (["montezuma-classifier", "--out", "{tmp}/m", "--members", "0"],
     {"type": "montezuma-classifier", "params": {**MZC_CELL, "members": 0}},
     "members must be an integer >= 1, not 0"),
    (["montezuma-classifier", "--out", "{tmp}/m", "--diversity-weight", "nan"],
     {"type": "montezuma-classifier", "params": {**MZC_CELL, "diversity_weight": float("nan")}},
     "diversity_weight must be a finite number >= 0, not nan"),
    (["montezuma-classifier", "--out", "{tmp}/m", "--marginal-weight", "-1"],
     {"type": "montezuma-classifier", "params": {**MZC_CELL, "marginal_weight": -1}},
     "marginal_weight must be a finite number >= 0, not -1.0"),
    (None, {"type": "montezuma-classifier", "params": {**MZC_CELL, "seed": -1}},
     "seeds must be an integer in [0, 2147483647], not -1"),
    (["montezuma-classifier", "--out", "{tmp}/m", "--threads", "0"], None,
     "threads must be an integer >= 1, not 0"),
    (["montezuma-policy", "--out", "{tmp}/p", "--steps", "0"],
     {"type": "montezuma-policy", "params": {**MZP_CELL, "steps": 0}},
     "steps must be an integer >= 1, not 0"),
    (["montezuma-policy", "--out", "{tmp}/p", "--executions", "0"],
     {"type": "montezuma-policy", "params": {**MZP_CELL, "executions": 0}},
     "executions must be an integer >= 1, not 0"),
    (None, {"type": "montezuma-policy", "params": {**MZP_CELL, "max_episode_steps": 0}},
     "max_episode_steps must be an integer >= 1, not 0"),
    (None, {"type": "montezuma-policy", "params": {**MZP_CELL, "ladder": 99}},
     "unknown ladder 99 (ladders are 0-11, see hypcli.envs.ladders.LADDERS)"),
    (["montezuma-policy", "--out", "{tmp}/p", "--threads", "0"], None,
     "threads must be an integer >= 1, not 0"),
]


@pytest.mark.parametrize("argv, stage, line", BAD_SETTINGS, ids=[b[2] for b in BAD_SETTINGS])
def test_a_bad_setting_gets_one_line_from_the_cli_and_from_a_spec(
        argv: list[str] | None, stage: dict | None, line: str, probe: dict[str, Path], tmp_path: Path,
        monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """The CLI and a sweep cell (its config made from YAML) refuse the same value with the
    same line, before anything is written."""
    import yaml

    monkeypatch.chdir(tmp_path)
    fill = (lambda v: v.format(tmp=tmp_path, **probe) if isinstance(v, str) else
            [fill(x) for x in v] if isinstance(v, list) else
            {k: fill(x) for k, x in v.items()} if isinstance(v, dict) else v)
    spec = tmp_path.parent / f"{tmp_path.name}-spec.yaml"
    if stage is not None:
        spec.write_text(yaml.safe_dump({"name": "bad", "runs": str(tmp_path / "runs"),
                                        "stages": [{"name": "cell", **fill(stage)}]}))
    lines = []
    for args in ([fill(argv)] if argv else []) + \
            ([["sweep", str(spec), "--dry-run"]] if stage else []):
        code, _, stderr = hyp(monkeypatch, capsys, *args)
        assert code == 2 and "Traceback" not in stderr, stderr
        lines.append(stderr.strip())
    assert all(got == f"error: {line}" for got in lines), lines
    assert sorted(p.name for p in tmp_path.iterdir()) == [], "refused before writing anything"


def test_resume_of_a_run_killed_before_its_first_checkpoint_starts_it_over(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture) -> None:
    """A run-agent killed before it saved a checkpoint has a run.json that says "training" and
    nothing to continue from: --resume trains it from the start, to an uninterrupted run's
    records."""
    whole = tiny_agent(tmp_path / "whole")
    killed = tiny_agent(tmp_path / "killed")
    shutil.rmtree(killed / "checkpoint")
    (killed / "records.json").unlink()
    record = json.loads((killed / "run.json").read_text())
    (killed / "run.json").write_text(json.dumps({**record, "status": "training"}))
    args = ["run-agent", "--method", "perfect", "--steps", "120", *TINY_AGENT, "--quiet"]
    code, _, stderr = hyp(monkeypatch, capsys, *args, "--out", killed)
    assert code == 2 and "pass --force to replace it or --resume to continue it" in stderr
    code, _, stderr = hyp(monkeypatch, capsys, *args, "--out", killed, "--resume")
    assert code == 0, stderr
    assert (killed / "records.json").read_text() == (whole / "records.json").read_text()
    assert json.loads((killed / "run.json").read_text())["status"] == "complete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["killed", "whole"]
