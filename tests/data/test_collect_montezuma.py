"""`hyp collect montezuma`: labeled and unlabeled ClimbDownLadder datasets."""

from __future__ import annotations

import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

from hypcli.data.collect_montezuma import MontezumaCollectConfig, collect_montezuma, resolve_rooms
from hypcli.data.schema import open_dataset
from hypcli.envs.ladders import LADDER_ROOMS, base_distance, labels
from hypcli.envs.montezuma import STANDING_STATUS
from hypcli.errors import HypError

TINY = dict(offset=4, placement_steps=2, explore_episodes=2, explore_steps=12)


@pytest.fixture(scope="module")
def labeled(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("mz") / "labeled.h5"
    return collect_montezuma(MontezumaCollectConfig(rooms=[1, 6], out=out, **TINY),
                             show_progress=False).path


def test_labeled_dataset(labeled: Path) -> None:
    ds = open_dataset(labeled)
    assert ds.domain == "montezuma" and ds.role == "labeled"
    assert ds.observations.shape[1:] == (4, 84, 84) and ds.observations.dtype == np.uint8
    room, x, y, status = (ds.state[k] for k in ("room", "x", "y", "status"))
    assert set(np.unique(room)) == {1, 6}
    label = ds.labels["ClimbDownLadder"]
    for r in (1, 6):  # both rooms give positives and negatives
        assert set(np.unique(label[room == r])) == {0, 1}
    # labels agree with the table (standing is a subset of these statuses)
    assert np.all(np.isin(status[label == 1], STANDING_STATUS))
    assert np.all(label <= labels(room, x, y, np.ones(len(room), bool)))
    assert np.allclose(ds.state["distance"], base_distance(room, x, y))
    assert np.all(ds.state["distance"][label == 1] <= 7)
    assert not np.any(ds.observations[:, 0].reshape(len(ds), -1).max(axis=1) == 0)  # no blank stacks
    config = json.loads(ds.attrs["collection_config"])
    assert config["rooms"] == [1, 6] and config["seed"] == 0 and ds.seeds == [0]
    assert "ale-py" in json.loads(ds.attrs["provenance"])["versions"]


def test_deterministic(labeled: Path, tmp_path: Path) -> None:
    again = collect_montezuma(MontezumaCollectConfig(rooms=[1, 6], out=tmp_path / "b.h5", **TINY),
                              show_progress=False).path
    a, b = open_dataset(labeled), open_dataset(again)
    assert hashlib.sha1(a.observations).digest() == hashlib.sha1(b.observations).digest()
    for k in a.state:
        assert np.array_equal(a.state[k], b.state[k])
    other = collect_montezuma(MontezumaCollectConfig(rooms=[6], out=tmp_path / "c.h5", seed=1, **TINY),
                              show_progress=False).path
    assert not np.array_equal(open_dataset(other).state["x"], a.state["x"][a.state["room"] == 6])


def test_unlabeled_rooms_without_ladders(tmp_path: Path) -> None:
    result = collect_montezuma(MontezumaCollectConfig(rooms=[8, 9], out=tmp_path / "u.h5",
                                                      unlabeled=True, **TINY), show_progress=False)
    ds = open_dataset(result.path)
    assert ds.role == "unlabeled" and ds.dataset_id == "hypcli/montezuma/unlabeled-v0"
    in8 = ds.state["room"] == 8
    assert in8.any() and (~in8).any()
    assert not ds.labels["ClimbDownLadder"][in8].any()
    assert np.all(np.isinf(ds.state["distance"][in8]))
    assert [s.room for s in result.rooms] == [8, 9]


def test_resolve_rooms() -> None:
    assert resolve_rooms(None, unlabeled=False) == list(LADDER_ROOMS)
    assert resolve_rooms(None, unlabeled=True) == list(range(24))
    assert resolve_rooms([1, 0, 1, 4], unlabeled=False) == [1, 0, 4]
    with pytest.raises(HypError, match="room 8 has no ladder"):
        resolve_rooms([1, 8], unlabeled=False)
    with pytest.raises(HypError, match="unknown room 24"):
        resolve_rooms([24], unlabeled=True)
    assert math.isinf(base_distance(np.array([12]), np.array([0]), np.array([0]))[0])


def test_cli(tmp_path: Path, monkeypatch, capsys) -> None:
    from cli_in_process import hyp

    out = tmp_path / "r1.h5"
    code, stdout, stderr = hyp(monkeypatch, capsys, "collect", "montezuma", "--rooms", "1", "--out", out,
                               "--offset", "2", "--placement-steps", "1", "--explore-episodes", "1",
                               "--explore-steps", "5", "--quiet")
    assert code == 0, stderr
    assert "ClimbDownLadder" in stdout and out.exists()
    for args, words in (((("--rooms", "8")), ("room 8 has no ladder",)),
                        (("--rooms", "25"), ("unknown room 25",)),
                        (("--rooms", "one"), ("cannot read rooms",)),
                        (("--rooms", "1"), ("exists", "--force"))):
        code, _, stderr = hyp(monkeypatch, capsys, "collect", "montezuma", *args, "--out", out, "--quiet")
        assert code == 2 and "Traceback" not in stderr
        lines = stderr.strip().splitlines()
        assert len(lines) == 1 and all(w in lines[0] for w in words), stderr
