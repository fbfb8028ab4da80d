"""`hyp train-classifiers`, `hyp eval-classifiers` and `hyp saliency`: outputs and bad input."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch


TINY = ["--arch", "small", "--epochs", "1", "--members", "2", "--quiet"]
sys.path.insert(0, str(Path(__file__).parents[1]))
from cli_in_process import hyp, hyp_outside_a_test  # noqa: E402


@pytest.fixture(autouse=True)
def in_tmp_path(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Commands run in a scratch folder, so a default --out never lands in the checkout."""
    monkeypatch.chdir(tmp_path)




def one_line_error(result: tuple[int, str, str], *words: str) -> None:
    code, _, stderr = result
    assert code != 0
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in stderr, stderr
    for word in words:
        assert word in lines[0], lines[0]


@pytest.fixture(scope="module")
def cli_run(minigrid_labeled: Path, minigrid_unlabeled: Path,
            tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A divdis run made by `hyp train-classifiers`."""
    out = tmp_path_factory.mktemp("cli") / "divdis-s0"
    code, stdout, stderr = hyp_outside_a_test(
        "train-classifiers", "--labeled", minigrid_labeled, "--unlabeled", minigrid_unlabeled,
        "--subgoal", "CollectRedKey,GoToGoal", "--method", "divdis", "--seed", "0", "--out", out,
        "--threads", "1", *TINY)
    assert code == 0, stderr
    assert "CollectRedKey" in stdout and f"wrote {out}" in stdout
    return out


def test_eval_reports_members_and_best(cli_run: Path, minigrid_labeled: Path,
                                       minigrid_unlabeled: Path, tmp_path: Path, monkeypatch,
                                       capsys) -> None:
    report = tmp_path / "eval.json"
    code, stdout, stderr = hyp(monkeypatch, capsys, "eval-classifiers", cli_run, "--data",
                               minigrid_unlabeled, "--data", minigrid_labeled, "--json", report)
    assert code == 0, stderr
    assert "best member per subgoal" in stdout and "TRAINING DATA" in stdout
    record = json.loads(report.read_text())
    assert record["method"] == "divdis" and record["k"] == 2
    held_out, train = record["datasets"]
    assert held_out["role"] == "unlabeled" and held_out["used_in_training"] == "unlabeled"
    assert train["used_in_training"] == "labeled"
    entry = held_out["subgoals"]["CollectRedKey"]
    assert len(entry["members"]) == 2
    for member in entry["members"]:
        assert {"accuracy", "balanced_accuracy", "precision", "recall", "tp", "fn"} <= set(member)
        assert member["n"] == held_out["num_samples"]
    assert record["best_by"] == "balanced_accuracy"  # the default
    best = max(m["balanced_accuracy"] for m in entry["members"])
    assert entry["best"]["balanced_accuracy"] == best
    assert "per task" in stdout and "prec" in stdout and "worst" in stdout
    tasks = entry["per_task"]["tasks"]
    assert [t["task"] for t in tasks] == sorted(held_out["seeds"])
    assert sum(t["n"] for t in tasks) == held_out["num_samples"]
    assert entry["per_task"]["summary"]["mean"] == pytest.approx(
        np.mean([t["best"]["balanced_accuracy"] for t in tasks]))
    # the numbers agree with predictions made through the loader
    from hypcli.classifiers import load_classifier_run
    from hypcli.data.schema import open_dataset

    ds = open_dataset(minigrid_unlabeled)
    probs = load_classifier_run(cli_run).predict(ds.observations, "CollectRedKey")
    acc = ((probs > 0.5) == (ds.labels["CollectRedKey"] == 1)[:, None]).mean(0)
    np.testing.assert_allclose([m["accuracy"] for m in entry["members"]], acc)


def test_saliency_writes_pngs(cli_run: Path, minigrid_labeled: Path, tmp_path: Path,
                              monkeypatch, capsys) -> None:
    out = tmp_path / "sal"
    code, stdout, stderr = hyp(monkeypatch, capsys, "saliency", cli_run, "--data",
                               minigrid_labeled, "--out", out, "--num", "2")
    assert code == 0, stderr
    for subgoal in ("CollectRedKey", "GoToGoal"):
        assert (out / f"{subgoal}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    record = json.loads((out / "saliency.json").read_text())
    assert [len(m["indices"]) for m in record["maps"]] == [2, 2]
    assert [m["labels"] for m in record["maps"]] == [[1, 0], [1, 0]]


def test_saliency_maps_are_per_member_input_gradients(cli_run: Path, minigrid_labeled: Path) -> None:
    from hypcli.classifiers import load_classifier_run
    from hypcli.classifiers.saliency import saliency_maps
    from hypcli.data.schema import open_dataset

    run = load_classifier_run(cli_run)
    obs = open_dataset(minigrid_labeled).observations[:2]
    maps, probs = saliency_maps(run, obs, "GoToGoal")
    assert maps.shape == (2, 2, 84, 84) and probs.shape == (2, 2)
    member = run.model.member_module(3)                      # GoToGoal member 1
    x = (torch.from_numpy(obs).float() / 255).requires_grad_(True)
    logits = member(x)
    (logits[:, 1] - logits[:, 0]).sum().backward()
    np.testing.assert_allclose(maps[:, 1], x.grad.sum(1).numpy(), rtol=1e-4, atol=1e-6)


def test_resume_and_existing_output(cli_run: Path, minigrid_labeled: Path, monkeypatch,
                                    capsys) -> None:
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                       "--method", "cnn", "--out", cli_run, *TINY[:-3]), "exists", "--resume")
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--resume", "--out", cli_run,
                       "--lr", "0.5"), "lr", "0.5")
    code, stdout, stderr = hyp(monkeypatch, capsys, "train-classifiers", "--resume", "--out",
                               cli_run, "--quiet")  # finished: nothing left to do
    assert code == 0, stderr


def test_print_config_is_a_preset(minigrid_labeled: Path, tmp_path: Path, monkeypatch,
                                  capsys) -> None:
    code, stdout, _ = hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                          "--method", "standard", "--lr", "0.003", "--print-config")
    assert code == 0 and "lr: 0.003" in stdout and "members: 3" in stdout
    preset = tmp_path / "mine.yaml"
    preset.write_text(stdout.replace("members: 3", "members: 4"))
    code, stdout, _ = hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                          "--method", "standard", "--preset", preset, "--l2", "0", "--print-config")
    assert code == 0 and "members: 4" in stdout and "lr: 0.003" in stdout and "l2: 0.0" in stdout
    assert "patch_lookup: true" in stdout  # the minigrid preset's
    code, stdout, _ = hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                          "--method", "cnn", "--no-patch-lookup", "--print-config")
    assert code == 0 and "patch_lookup: false" in stdout
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                       "--preset", "montezuma", "--method", "cnn"), "montezuma")


# -- bad input: one line on stderr, non-zero exit ---------------------------------------------

def test_labeled_file_without_positives(minigrid_labeled: Path, tmp_path: Path, monkeypatch,
                                        capsys) -> None:
    no_goal = tmp_path / "no-goal.h5"
    shutil.copy(minigrid_labeled, no_goal)
    with h5py.File(no_goal, "r+") as f:
        f["labels"]["GoToGoal"][...] = np.int8(0)
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--labeled", no_goal, "--subgoal",
                       "GoToGoal", "--method", "cnn", *TINY), "no positive", "GoToGoal")
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--labeled", no_goal, "--method",
                       "cnn", *TINY), "no positive", "GoToGoal")


def test_mismatched_observation_shapes(minigrid_labeled: Path, tmp_path: Path, monkeypatch,
                                       capsys) -> None:
    from hypcli.data.schema import DOMAINS, write_dataset

    n, spec = 4, DOMAINS["montezuma"]
    frames = tmp_path / "stacks.h5"
    write_dataset(frames, domain="montezuma", role="unlabeled", env_id="test", seeds=[0], config={},
                  observations=np.zeros((n, spec.channels, 84, 84), np.uint8),
                  labels={s: np.zeros(n, np.int8) for s in spec.subgoals},
                  state={name: np.zeros((n, *shape), dtype)
                         for name, (shape, dtype) in spec.state_fields.items()})
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                       "--unlabeled", frames, *TINY), "shapes differ", "(4, 84, 84)")


def test_unlabeled_file_as_labeled(minigrid_unlabeled: Path, monkeypatch, capsys) -> None:
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_unlabeled,
                       "--unlabeled", minigrid_unlabeled, *TINY), "unlabeled", "evaluation only")


def test_unknown_method_and_subgoal(minigrid_labeled: Path, minigrid_unlabeled: Path,
                                    monkeypatch, capsys) -> None:
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                       "--method", "boosting", *TINY), "unknown method", "boosting")
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                       "--unlabeled", minigrid_unlabeled, "--subgoal", "OpenBlueDoor", *TINY),
                   "unknown subgoal", "OpenBlueDoor")
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                       "--method", "divdis", *TINY), "needs unlabeled")
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                       "--method", "cnn", *TINY, "--arch", "resnet"), "unknown arch")


def test_checkpoints_from_another_schema(cli_run: Path, minigrid_labeled: Path, tmp_path: Path,
                                         monkeypatch, capsys) -> None:
    from hypcli.classifiers import load_classifier_run
    from hypcli.errors import HypError

    def copy(name: str) -> Path:
        return Path(shutil.copytree(cli_run, tmp_path / name))

    newer = copy("newer")
    record = json.loads((newer / "run.json").read_text())
    (newer / "run.json").write_text(json.dumps({**record, "schema_version": 99}))
    one_line_error(hyp(monkeypatch, capsys, "eval-classifiers", newer, "--data", minigrid_labeled),
                   "schema version 99")
    foreign = copy("foreign")
    (foreign / "run.json").write_text(json.dumps({**record, "format": "someone.else"}))
    one_line_error(hyp(monkeypatch, capsys, "saliency", foreign, "--data", minigrid_labeled),
                   "not a hypcli classifier run")
    model_schema = copy("model-schema")
    obj = torch.load(model_schema / "model.pt", weights_only=True)
    torch.save({**obj, "schema_version": 0}, model_schema / "model.pt")
    one_line_error(hyp(monkeypatch, capsys, "eval-classifiers", model_schema, "--data",
                       minigrid_labeled), "model.pt", "schema version 0")
    other_torch = copy("other-torch")
    torch.save({"state_dict": obj["state_dict"]}, other_torch / "model.pt")
    one_line_error(hyp(monkeypatch, capsys, "eval-classifiers", other_torch, "--data",
                       minigrid_labeled), "not a hypcli classifier file")
    garbage = copy("garbage")
    (garbage / "model.pt").write_bytes(b"not a checkpoint at all")
    one_line_error(hyp(monkeypatch, capsys, "eval-classifiers", garbage, "--data",
                       minigrid_labeled), "not a hypcli classifier file")
    resumed = copy("resumed-checkpoint")
    torch.save({"format": "hypcli.classifiers.checkpoint", "schema_version": 7},
               resumed / "checkpoints" / "last.pt")
    one_line_error(hyp(monkeypatch, capsys, "train-classifiers", "--resume", "--out", resumed,
                       "--epochs", "2", "--quiet"), "last.pt", "schema version 7")
    one_line_error(hyp(monkeypatch, capsys, "eval-classifiers", tmp_path / "nowhere", "--data",
                       minigrid_labeled), "no such classifier run")
    for bad in (newer, foreign, model_schema, other_torch, garbage):
        with pytest.raises(HypError):
            load_classifier_run(bad)
