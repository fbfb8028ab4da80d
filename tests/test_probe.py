"""The hostile-user probe of issue 12, kept as tests: bad input gets one line on stderr, a
non-zero exit and no traceback, and is refused before any work; plus the focused checks of
locking, stale temporary files, --force replacement and diverging training."""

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
                         ("badsnapshot", lambda p: (p / "checkpoint" / "agent.pkl").write_text("garbage"))):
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
    return paths


CLASSIFY = ["train-classifiers", "--labeled", "{labeled}", "--method", "cnn", "--subgoal",
            "GoToGoal", "--arch", "small", "--epochs", "1", "--quiet"]
AGENT = ["run-agent", "--method", "perfect", "--steps", "100000", "--quiet"]
CASES = [
    # corrupt model files, through the one guarded loader
    (["eval-classifiers", "{badmodel}", "--data", "{labeled}"], 2, "model.pt: damaged or not"),
    (["train-options", "--classifiers", "{badmodel}", "--out", "{tmp}/o", "--quiet"], 2,
     "model.pt: damaged or not"),
    (["run-agent", "--method", "cnn", "--classifiers", "{badmodel}", "--out", "{tmp}/a"], 2,
     "model.pt: damaged or not"),
    (["train-classifiers", "--resume", "--out", "{badckpt}", "--epochs", "2", "--quiet"], 2,
     "last.pt: damaged or not"),
    ([*AGENT, "--resume", "--out", "{badsnapshot}"], 2, "damaged or not a `hyp run-agent` checkpoint"),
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
    ([*CLASSIFY, "--out", "{tmp}/r", "--lr", "nan"], 2, "nan is not a finite number"),
    ([*CLASSIFY, "--out", "{tmp}/r", "--lr", "inf"], 2, "inf is not a finite number"),
    ([*CLASSIFY, "--out", "{tmp}/r", "--diversity-weight", "nan"], 2, "not a finite number"),
    ([*CLASSIFY, "--out", "{tmp}/r", "--l2", "inf"], 2, "not a finite number"),
    (["eval-classifiers", "{run}", "--data", "{labeled}", "--threshold", "nan"], 2,
     "not a finite number"),
    (["saliency", "{run}", "--data", "{labeled}", "--smooth", "inf"], 2, "not a finite number"),
    (["train-options", "--out", "{tmp}/o", "--chain-starts", "nan"], 2, "not a finite number"),
    (["collect", "minigrid", "--seeds", "99999999999", "--out", "{tmp}/x.h5"], 2, "too large"),
    ([*AGENT, "--out", "{tmp}/a", "--seed", "99999999999"], 2, "less than or equal to 2147483647"),
    ([*AGENT, "--out", "{tmp}/a", "--task-seed", "99999999999"], 2, "less than or equal"),
    (["collect", "minigrid", "--rng-seed", "-3", "--out", "{tmp}/x.h5"], 2,
     "greater than or equal to 0"),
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
    (["run-agent", "--method", "perfect", "--steps", "100", "--resume", "--out", "{agents}/perfect"],
     2, "has taken 120 steps already"),
    # datasets
    (["inspect", "{groupobs}"], 2, "'observations' is not an array"),
    (["inspect", "{dir}"], 2, "is a directory, not a dataset file"),
    ([*CLASSIFY, "--labeled", "{dir}", "--out", "{tmp}/r"], 2, "is a directory, not a dataset file"),
    # figure names
    (["plot", "{agents}", "--out", "{tmp}/f", "--subgoal", "Fly"], 2, "unknown subgoal 'Fly'"),
    (["plot", "{agents}", "--out", "{tmp}/f", "--method", "foo"], 2, "unknown method 'foo'"),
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
    out = tmp_path / "big.h5"
    proc = subprocess.Popen([sys.executable, "-m", "hypcli", "collect", "minigrid", "--seeds",
                             "0-9", "--random-placements", "3000", "--out", str(out), "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while time.time() < deadline and not list(tmp_path.glob("big.h5.tmp-*")):
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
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
