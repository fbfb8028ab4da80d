"""Training: the run folder, save/load/predict, determinism, resume, and unlabeled labels."""

from __future__ import annotations

import csv
import json
import shutil
from dataclasses import replace
from pathlib import Path

import h5py
import numpy as np
import pytest
import torch
import yaml

from hypcli.classifiers import (ClassifierConfig, load_classifier_run, load_training_data,
                                resolve_config, train_classifiers)
from hypcli.provenance import sha256
from hypcli.errors import HypError
from synthetic_ambiguous import ambiguous_data

FAST = dict(arch="small", epochs=1, lr=1e-3)


def synthetic_config(method: str, epochs: int = 3, seed: int = 0) -> ClassifierConfig:
    return ClassifierConfig(domain="synthetic", method=method, seed=seed, arch="small", members=2,
                            lr=2e-3, diversity_weight=1.0, l2=1e-4, batch_size=64,
                            unlabeled_batch_size=64, epochs=epochs)


def small_synthetic():
    data, _, _ = ambiguous_data(0, labeled=128, unlabeled=128, test=8)
    return data


def weights(run_dir: Path) -> dict[str, torch.Tensor]:
    return torch.load(run_dir / "model.pt", weights_only=True)["state_dict"]


def assert_same_weights(a: Path, b: Path) -> None:
    wa, wb = weights(a), weights(b)
    assert wa.keys() == wb.keys()
    for key in wa:
        assert torch.equal(wa[key], wb[key]), key


def metric_rows(run_dir: Path) -> list[dict[str, str]]:
    with open(run_dir / "metrics.csv") as f:
        return [{k: v for k, v in row.items() if k != "seconds"} for row in csv.DictReader(f)]


@pytest.fixture(scope="module")
def minigrid_run(minigrid_labeled: Path, minigrid_unlabeled: Path,
                 tmp_path_factory: pytest.TempPathFactory) -> Path:
    domain, data = load_training_data([minigrid_labeled], [minigrid_unlabeled],
                                      "CollectRedKey,OpenRedDoor", "divdis")
    config = resolve_config(domain, None, method="divdis", members=2, **FAST)
    out = tmp_path_factory.mktemp("runs") / "divdis"
    train_classifiers(config, data, out, show_progress=False)
    return out


def test_run_folder_records_everything(minigrid_run: Path, minigrid_labeled: Path,
                                       minigrid_unlabeled: Path) -> None:
    names = sorted(p.name for p in minigrid_run.iterdir())
    assert names == ["checkpoints", "config.yaml", "data.json", "metrics.csv", "model.pt",
                     "provenance.json", "run.json"]
    assert not list(minigrid_run.rglob("*.tmp-*"))
    config = yaml.safe_load((minigrid_run / "config.yaml").read_text())
    assert config["method"] == "divdis" and config["lr"] == 1e-3 and config["l2"] == 1e-4
    assert config["subgoals"] == ["CollectRedKey", "OpenRedDoor"] and config["preset"] == "minigrid"
    data = json.loads((minigrid_run / "data.json").read_text())["datasets"]
    assert [(d["used_as"], d["sha256"]) for d in data] == [
        ("labeled", sha256(minigrid_labeled)), ("unlabeled", sha256(minigrid_unlabeled))]
    prov = json.loads((minigrid_run / "provenance.json").read_text())
    assert "git_commit" in prov and "torch" in prov["versions"]
    record = json.loads((minigrid_run / "run.json").read_text())
    assert record["status"] == "complete" and record["k"] == 2
    rows = metric_rows(minigrid_run)
    assert len(rows) == 1 and {"loss", "ce/CollectRedKey", "div/OpenRedDoor",
                               "train_acc/OpenRedDoor/1"} <= set(rows[0])


def test_save_load_predict_round_trip(minigrid_run: Path, minigrid_labeled: Path) -> None:
    from hypcli.data.schema import open_dataset

    run = load_classifier_run(minigrid_run)
    assert (run.domain, run.method, run.subgoals, run.k) == \
        ("minigrid", "divdis", ("CollectRedKey", "OpenRedDoor"), 2)
    obs = open_dataset(minigrid_labeled).observations[:40]
    both = run.predict_all(obs)
    assert set(both) == {"CollectRedKey", "OpenRedDoor"}
    for subgoal, probs in both.items():
        alone = run.predict(obs, subgoal)
        assert alone.shape == (40, 2) and alone.dtype == np.float32
        assert ((alone >= 0) & (alone <= 1)).all()
        np.testing.assert_allclose(alone, probs, rtol=1e-5, atol=1e-6)
    # the same numbers as the stored networks, run one by one on [0, 1] frames
    member = run.model.member_module(3)
    with torch.no_grad():
        direct = member(torch.from_numpy(obs).float() / 255).softmax(-1)[:, 1].numpy()
    np.testing.assert_allclose(both["OpenRedDoor"][:, 1], direct, rtol=1e-4, atol=1e-5)
    # a reload predicts the same
    np.testing.assert_array_equal(load_classifier_run(minigrid_run / "model.pt").predict(
        obs, "CollectRedKey"), both["CollectRedKey"])
    with pytest.raises(HypError, match="uint8"):
        run.predict(obs.astype(np.float32), "CollectRedKey")
    with pytest.raises(HypError, match="shape"):
        run.predict(obs[:, :2], "CollectRedKey")
    with pytest.raises(HypError, match="no subgoal"):
        run.predict(obs, "GoToGoal")


def test_unlabeled_labels_are_never_read(minigrid_labeled: Path, minigrid_unlabeled: Path,
                                         minigrid_run: Path, tmp_path: Path) -> None:
    scrambled = tmp_path / "scrambled.h5"
    shutil.copy(minigrid_unlabeled, scrambled)
    with h5py.File(scrambled, "r+") as f:
        for name in f["labels"]:
            f["labels"][name][...] = np.int8(-1)
    domain, data = load_training_data([minigrid_labeled], [scrambled],
                                      "CollectRedKey,OpenRedDoor", "divdis")
    config = resolve_config(domain, None, method="divdis", members=2, **FAST)
    train_classifiers(config, data, tmp_path / "run", show_progress=False)
    assert_same_weights(minigrid_run, tmp_path / "run")


def test_deterministic_at_a_fixed_seed(tmp_path: Path) -> None:
    data = small_synthetic()
    for name in ("a", "b"):
        train_classifiers(synthetic_config("divdis", epochs=2), data, tmp_path / name,
                          show_progress=False)
    assert_same_weights(tmp_path / "a", tmp_path / "b")
    assert metric_rows(tmp_path / "a") == metric_rows(tmp_path / "b")
    train_classifiers(synthetic_config("divdis", epochs=2, seed=1), data, tmp_path / "c",
                      show_progress=False)
    assert not torch.equal(weights(tmp_path / "a")["fc1_weight"], weights(tmp_path / "c")["fc1_weight"])


class Stop(KeyboardInterrupt):
    pass


@pytest.mark.parametrize("method,stop_after", [("standard", 1), ("divdis", 2), ("dbat", 1),
                                               ("dbat", 3), ("cnn", 1)])
def test_resume_equals_uninterrupted(method: str, stop_after: int, tmp_path: Path) -> None:
    data = small_synthetic()
    full, cut = tmp_path / "full", tmp_path / "cut"
    train_classifiers(synthetic_config(method), data, full, show_progress=False)
    seen = []

    def interrupt(advance: int, info: str = "") -> None:
        seen.append(info)
        if len(seen) == stop_after:
            raise Stop

    with pytest.raises(Stop):
        train_classifiers(synthetic_config(method), data, cut, show_progress=False,
                          progress=interrupt)
    assert not (cut / "model.pt").exists()
    with pytest.raises(HypError, match="has not finished"):
        load_classifier_run(cut)
    run = train_classifiers(synthetic_config(method), data, cut, resume=True, show_progress=False)
    assert_same_weights(full, cut)
    assert metric_rows(full) == metric_rows(cut)
    phases = {int(r["phase"]) for r in metric_rows(full)}
    assert phases == ({0, 1} if method == "dbat" else {0})
    assert run.k == (1 if method == "cnn" else 2)


def test_resume_can_extend_epochs(tmp_path: Path) -> None:
    data = small_synthetic()
    train_classifiers(synthetic_config("divdis", epochs=3), data, tmp_path / "three",
                      show_progress=False)
    train_classifiers(synthetic_config("divdis", epochs=2), data, tmp_path / "more",
                      show_progress=False)
    train_classifiers(synthetic_config("divdis", epochs=3), data, tmp_path / "more", resume=True,
                      show_progress=False)
    assert_same_weights(tmp_path / "three", tmp_path / "more")
    with pytest.raises(HypError, match="lr"):
        config = synthetic_config("divdis", epochs=3)
        config.lr = 0.5
        train_classifiers(config, data, tmp_path / "more", resume=True, show_progress=False)


def test_dbat_trains_members_in_turn(tmp_path: Path) -> None:
    data = small_synthetic()
    train_classifiers(synthetic_config("dbat", epochs=2), data, tmp_path / "run",
                      show_progress=False)
    rows = metric_rows(tmp_path / "run")
    assert [(r["phase"], r["epoch"]) for r in rows] == [("0", "1"), ("0", "2"), ("1", "1"), ("1", "2")]
    assert rows[0]["train_acc/Ambiguous/1"] == "" and rows[2]["train_acc/Ambiguous/0"] == ""
    assert float(rows[0]["div"]) == 0.0 and float(rows[2]["div"]) > 0.0


def test_authors_network_with_dropout_and_batchnorm_resumes_exactly(
        minigrid_labeled: Path, minigrid_unlabeled: Path, tmp_path: Path) -> None:
    """Dropout masks come from a generator seeded per epoch and BatchNorm's statistics are
    saved, so a resumed run of the authors' network ends with the same weights. On every
    other labeled state and a quarter of the unlabeled ones: three batches an epoch."""
    domain, data = load_training_data([minigrid_labeled], [minigrid_unlabeled], "OpenRedDoor",
                                      "divdis")
    data = replace(data, observations=data.observations[::2], labels=data.labels[::2],
                   unlabeled=data.unlabeled[::4])
    assert 0 < data.labels.sum() < len(data.labels)

    def config():
        return resolve_config(domain, None, method="divdis", members=2, epochs=2, lr=1e-3,
                              batch_size=128, unlabeled_batch_size=64)

    assert config().arch == "minigrid"
    full, cut = tmp_path / "full", tmp_path / "cut"
    train_classifiers(config(), data, full, show_progress=False)

    def interrupt(advance: int, info: str = "") -> None:  # after the first epoch's checkpoint
        raise Stop

    with pytest.raises(Stop):
        train_classifiers(config(), data, cut, show_progress=False, progress=interrupt)
    train_classifiers(config(), data, cut, resume=True, show_progress=False)
    assert_same_weights(full, cut)
    state = weights(full)
    assert "bn_mean_0" in state and not torch.equal(state["bn_mean_0"], torch.zeros_like(state["bn_mean_0"]))
    assert not torch.equal(state["fc1_weight"][0], state["fc1_weight"][1])


def test_a_head_that_pools_over_cells_finds_the_door_in_other_layouts(
        minigrid_labeled: Path, minigrid_unlabeled: Path, tmp_path: Path) -> None:
    """Trained on seed 0's labels alone, the minigrid-cells network tells an open door from a
    closed one in layouts 1 and 2, whose doors sit elsewhere; the demo network, which flattens
    its feature map, ties the door to seed 0's door cell and fires on most frames there."""
    from hypcli.classifiers.evaluate import binary_metrics
    from hypcli.data.schema import open_dataset

    domain, data = load_training_data([minigrid_labeled], [], "OpenRedDoor", "cnn")
    held_out = open_dataset(minigrid_unlabeled)
    labels = held_out.labels["OpenRedDoor"]
    scores = {}
    for preset in ("minigrid-cells", "minigrid-demo"):
        config = resolve_config(domain, preset, method="cnn", seed=0)
        run = train_classifiers(config, data, tmp_path / preset, show_progress=False)
        probs = run.predict(held_out.observations, "OpenRedDoor")[:, 0]
        scores[preset] = binary_metrics(probs, labels)
    assert scores["minigrid-cells"]["balanced_accuracy"] > 0.95
    assert scores["minigrid-demo"]["balanced_accuracy"] < 0.8
    assert scores["minigrid-demo"]["recall"] > 0.9 and scores["minigrid-demo"]["precision"] < 0.6
