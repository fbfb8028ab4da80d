"""The HDF5 dataset format: round trip and every kind of bad file."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from hypcli.data.schema import DOMAINS, SCHEMA_VERSION, open_dataset, write_dataset
from hypcli.errors import DatasetError


def tiny_arrays(n: int = 5) -> tuple[np.ndarray, dict, dict]:
    rng = np.random.default_rng(0)
    obs = rng.integers(0, 256, (n, 3, 84, 84), dtype=np.uint8)
    labels = {s: rng.integers(-1, 2, n).astype(np.int8) for s in DOMAINS["minigrid"].subgoals}
    state = {name: np.zeros((n, *shape), dtype=dtype)
             for name, (shape, dtype) in DOMAINS["minigrid"].state_fields.items()}
    return obs, labels, state


def write_tiny(path: Path, **overrides) -> Path:
    obs, labels, state = tiny_arrays()
    kwargs = dict(domain="minigrid", role="labeled", env_id="hypcli/DoorMultiKey-v0", seeds=[0],
                  config={"note": "test"}, observations=obs, labels=labels, state=state)
    kwargs.update(overrides)
    return write_dataset(path, **kwargs)


def test_save_load(tmp_path: Path) -> None:
    obs, labels, state = tiny_arrays()
    path = write_tiny(tmp_path / "d.h5")
    ds = open_dataset(path)
    assert np.array_equal(ds.observations, obs)
    assert all(np.array_equal(ds.labels[k], v) for k, v in labels.items())
    assert all(np.array_equal(ds.state[k], v) for k, v in state.items())
    assert ds.dataset_id == "hypcli/doormultikey/labeled-v0" and ds.role == "labeled"
    assert ds.attrs["schema_version"] == SCHEMA_VERSION and "git_commit" in ds.attrs
    with h5py.File(path) as f:
        assert f["observations"].chunks[1:] == (3, 84, 84), "chunks hold whole frames"
        assert f["observations"].compression == "gzip"


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    path = write_tiny(tmp_path / "d.h5")
    with pytest.raises(DatasetError, match="--force"):
        write_tiny(path)
    write_tiny(path, force=True)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="no such file"):
        open_dataset(tmp_path / "absent.h5")


def test_not_hdf5(tmp_path: Path) -> None:
    path = tmp_path / "text.h5"
    path.write_text("hello")
    with pytest.raises(DatasetError, match="not an HDF5 file"):
        open_dataset(path)


def test_truncated(tmp_path: Path) -> None:
    path = write_tiny(tmp_path / "d.h5")
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(DatasetError, match="cannot read|truncated"):
        open_dataset(path)


def test_wrong_schema_version(tmp_path: Path) -> None:
    path = write_tiny(tmp_path / "d.h5")
    with h5py.File(path, "a") as f:
        f.attrs["schema_version"] = 99
    with pytest.raises(DatasetError, match="schema version 99"):
        open_dataset(path)


def test_wrong_shapes(tmp_path: Path) -> None:
    obs, _, _ = tiny_arrays()
    with pytest.raises(DatasetError, match="observations have shape"):
        write_tiny(tmp_path / "d.h5", observations=obs[:, :, :64, :64])
    path = write_tiny(tmp_path / "d.h5")
    with h5py.File(path, "a") as f:
        del f["labels/GoToGoal"]
        f["labels/GoToGoal"] = np.zeros(3, dtype=np.int8)
    with pytest.raises(DatasetError, match="labels/GoToGoal has shape"):
        open_dataset(path)


def test_unknown_subgoal(tmp_path: Path) -> None:
    path = write_tiny(tmp_path / "d.h5")
    with h5py.File(path, "a") as f:
        f["labels/FlyToMoon"] = np.zeros(5, dtype=np.int8)
    with pytest.raises(DatasetError, match="unknown subgoal 'FlyToMoon'"):
        open_dataset(path)


def test_not_a_hypcli_file(tmp_path: Path) -> None:
    path = tmp_path / "other.h5"
    with h5py.File(path, "w") as f:
        f["x"] = np.zeros(3)
    with pytest.raises(DatasetError, match="not a hypcli dataset"):
        open_dataset(path)


@pytest.mark.parametrize("member", ["observations", "labels/GoToGoal", "state/door"])
def test_array_stored_as_a_group(tmp_path: Path, member: str) -> None:
    path = write_tiny(tmp_path / "d.h5")
    with h5py.File(path, "a") as f:
        del f[member]
        f.create_group(member)
    with pytest.raises(DatasetError, match=f"'{member}' is not an array"):
        open_dataset(path)


def test_directory_is_named_as_a_directory(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="is a directory, not a dataset file"):
        open_dataset(tmp_path)
    with pytest.raises(DatasetError, match="is a directory"):
        write_tiny(tmp_path, force=True)
