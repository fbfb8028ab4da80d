"""The hypcli HDF5 dataset format: written, validated and opened here and nowhere else.

Layout of a file (schema version 1):

    /observations          (N, C, 84, 84) uint8, chunked by whole frames, gzip-compressed
    /labels/<Subgoal>      (N,) int8 per subgoal: 1 holds, 0 does not, -1 unknown
    /state/<field>         (N, ...) per-sample state (see DomainSpec.state_fields)
    attrs                  schema_version, dataset_id, domain, env_id, seeds, role,
                           subgoals, collection_config (JSON), provenance (JSON),
                           hypcli_version, git_commit, created, num_samples

`role` is "labeled" (labels are for training) or "unlabeled" (the labels are the truth,
kept for evaluation only; training must not read them).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from hypcli.atomic import atomic_path
from hypcli.errors import DatasetError
from hypcli.provenance import provenance

SCHEMA_VERSION = 1
OBS_SIDE = 84
FRAMES_PER_CHUNK = 32
GZIP_LEVEL = 1  # level 4 is 15% smaller on these frames but writes 2x slower
ROLES = ("labeled", "unlabeled")


@dataclass(frozen=True)
class DomainSpec:
    """What a domain's datasets hold: channels, subgoals and per-sample state fields."""

    channels: int
    subgoals: tuple[str, ...]
    state_fields: dict[str, tuple[tuple[int, ...], str]]


DOMAINS: dict[str, DomainSpec] = {
    "minigrid": DomainSpec(
        channels=3,
        subgoals=("CollectBlueKey", "CollectGreenKey", "CollectRedKey", "OpenRedDoor", "GoToGoal"),
        state_fields={
            "agent_pos": ((2,), "int16"),
            "agent_dir": ((), "int8"),
            "carrying": ((), "int8"),
            "door": ((), "int8"),
            "key_pos": ((3, 2), "int16"),
            "task_seed": ((), "int32"),
        },
    ),
    "montezuma": DomainSpec(
        channels=4,
        subgoals=("ClimbDownLadder",),
        state_fields={
            "room": ((), "int16"),
            "x": ((), "int16"),
            "y": ((), "int16"),
            "distance": ((), "float32"),  # to the nearest base in the room; inf: no base
            "status": ((), "uint8"),  # RAM 30: 0x00 standing, 0x3E/0x52 on a ladder, ...
        },
    ),
}


@dataclass
class SubgoalDataset:
    """A validated dataset held in memory: frames, labels per subgoal, per-sample state."""

    path: Path
    domain: str
    role: str
    dataset_id: str
    seeds: list[int]
    observations: np.ndarray
    labels: dict[str, np.ndarray]
    state: dict[str, np.ndarray]
    attrs: dict[str, Any] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.observations)

    @property
    def spec(self) -> DomainSpec:
        return DOMAINS[self.domain]


def dataset_id(domain: str, role: str, version: int = 0) -> str:
    """A Minari-style id, e.g. hypcli/doormultikey/labeled-v0."""
    env_name = {"minigrid": "doormultikey", "montezuma": "montezuma"}[domain]
    return f"hypcli/{env_name}/{role}-v{version}"


def _check_arrays(domain: str, observations: np.ndarray, labels: dict[str, np.ndarray],
                  state: dict[str, np.ndarray], where: str) -> None:
    spec = DOMAINS[domain]
    want = (spec.channels, OBS_SIDE, OBS_SIDE)
    if observations.ndim != 4 or tuple(observations.shape[1:]) != want:
        raise DatasetError(f"{where}: observations have shape {tuple(observations.shape)}, "
                           f"expected (N, {', '.join(map(str, want))})")
    if observations.dtype != np.uint8:
        raise DatasetError(f"{where}: observations are {observations.dtype}, expected uint8")
    n = observations.shape[0]
    missing = [s for s in spec.subgoals if s not in labels]
    if missing:
        raise DatasetError(f"{where}: missing labels for {', '.join(missing)}")
    for name, arr in labels.items():
        if name not in spec.subgoals:
            raise DatasetError(f"{where}: unknown subgoal '{name}' for domain {domain}")
        if arr.shape != (n,) or arr.dtype != np.int8:
            raise DatasetError(f"{where}: labels/{name} has shape {arr.shape} and dtype {arr.dtype}, "
                               f"expected ({n},) int8")
    for name, (shape, dtype) in spec.state_fields.items():
        if name not in state:
            raise DatasetError(f"{where}: missing state/{name}")
        arr = state[name]
        if arr.shape != (n, *shape) or arr.dtype != np.dtype(dtype):
            raise DatasetError(f"{where}: state/{name} has shape {arr.shape} and dtype {arr.dtype}, "
                               f"expected {(n, *shape)} {dtype}")


def write_dataset(path: Path, *, domain: str, role: str, env_id: str, seeds: list[int],
                  config: dict[str, Any], observations: np.ndarray, labels: dict[str, np.ndarray],
                  state: dict[str, np.ndarray], force: bool = False) -> Path:
    """Validate and write a dataset atomically: the file appears under `path` only when complete."""
    path = Path(path)
    if path.is_dir():
        raise DatasetError(f"{path} is a directory; name a file to write the dataset to")
    if path.exists() and not force:
        raise DatasetError(f"{path} exists; pass --force to overwrite it")
    if domain not in DOMAINS:
        raise DatasetError(f"unknown domain '{domain}' (known: {', '.join(DOMAINS)})")
    if role not in ROLES:
        raise DatasetError(f"unknown role '{role}' (known: {', '.join(ROLES)})")
    _check_arrays(domain, observations, labels, state, str(path))
    if len(observations) == 0:
        raise DatasetError(f"{path}: no states to write")
    prov = provenance()
    n = len(observations)
    with atomic_path(path) as tmp, h5py.File(tmp, "w") as f:
        f.create_dataset("observations", data=observations,
                         chunks=(max(1, min(n, FRAMES_PER_CHUNK)), *observations.shape[1:]),
                         compression="gzip", compression_opts=GZIP_LEVEL)
        for name in DOMAINS[domain].subgoals:
            f.create_dataset(f"labels/{name}", data=labels[name])
        for name in DOMAINS[domain].state_fields:
            f.create_dataset(f"state/{name}", data=state[name])
        f.attrs.update({
            "schema_version": SCHEMA_VERSION,
            "dataset_id": dataset_id(domain, role),
            "domain": domain,
            "env_id": env_id,
            "role": role,
            "seeds": np.asarray(seeds, dtype=np.int64),
            "subgoals": json.dumps(list(DOMAINS[domain].subgoals)),
            "collection_config": json.dumps(config, sort_keys=True),
            "provenance": json.dumps(prov, sort_keys=True),
            "hypcli_version": prov["versions"]["hypcli"],  # type: ignore[index]
            "git_commit": prov["git_commit"],
            "created": prov["created"],
            "num_samples": n,
        })
    return path


def _attr(f: h5py.File, name: str, where: str) -> Any:
    if name not in f.attrs:
        raise DatasetError(f"{where}: not a hypcli dataset (attribute '{name}' is missing)")
    value = f.attrs[name]
    return value.decode() if isinstance(value, bytes) else value


def _member(f: h5py.File, name: str, kind: type, where: str) -> Any:
    """f[name], which must be an HDF5 array (h5py.Dataset) or group (h5py.Group) as `kind` says."""
    want = "an array" if kind is h5py.Dataset else "a group"
    if name not in f:
        raise DatasetError(f"{where}: missing '{name}'")
    member = f[name]
    if not isinstance(member, kind):
        raise DatasetError(f"{where}: '{name}' is not {want}, as the schema requires")
    return member


def open_dataset(path: str | Path, *, load_observations: bool = True) -> SubgoalDataset:
    """Open and validate a dataset; every later stage reads datasets through this function.

    Raises DatasetError, with one line naming the problem, for a missing file, a file that is
    not HDF5 or is truncated, a wrong schema version, or arrays of the wrong shape.
    """
    path = Path(path)
    where = str(path)
    if path.is_dir():
        raise DatasetError(f"{where} is a directory, not a dataset file")
    if not path.is_file():
        raise DatasetError(f"{where}: no such file")
    if not h5py.is_hdf5(path):
        raise DatasetError(f"{where}: not an HDF5 file")
    try:
        with h5py.File(path, "r") as f:
            version = int(_attr(f, "schema_version", where))
            if version != SCHEMA_VERSION:
                raise DatasetError(f"{where}: schema version {version}, this hypcli reads version "
                                   f"{SCHEMA_VERSION}")
            domain = str(_attr(f, "domain", where))
            if domain not in DOMAINS:
                raise DatasetError(f"{where}: unknown domain '{domain}'")
            role = str(_attr(f, "role", where))
            if role not in ROLES:
                raise DatasetError(f"{where}: unknown role '{role}'")
            for name, kind in (("observations", h5py.Dataset), ("labels", h5py.Group),
                               ("state", h5py.Group)):
                _member(f, name, kind, where)
            obs_ds = f["observations"]
            if load_observations:
                observations = obs_ds[()]
            else:  # an empty stand-in with the right shape tail, for metadata-only reads
                observations = np.empty((obs_ds.shape[0], *obs_ds.shape[1:]), dtype=obs_ds.dtype) \
                    if obs_ds.ndim == 4 else obs_ds[()]
            labels = {name: _member(f, f"labels/{name}", h5py.Dataset, where)[()]
                      for name in f["labels"]}
            state = {name: _member(f, f"state/{name}", h5py.Dataset, where)[()]
                     for name in f["state"]}
            attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
            dataset_name = str(_attr(f, "dataset_id", where))
            seeds = _seeds(_attr(f, "seeds", where), where)
    except DatasetError:
        raise
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        raise DatasetError(f"{where}: cannot read the file ({exc.__class__.__name__}: "
                           f"{str(exc).splitlines()[0] if str(exc) else 'corrupt data'})") from None
    _check_arrays(domain, observations, labels, state, where)
    if len(observations) == 0:
        raise DatasetError(f"{where}: holds no states")
    for name, arr in labels.items():
        if not np.isin(arr, (-1, 0, 1)).all():
            raise DatasetError(f"{where}: labels/{name} holds values other than -1, 0 and 1")
    return SubgoalDataset(path=path, domain=domain, role=role, dataset_id=dataset_name,
                          seeds=seeds, observations=observations, labels=labels, state=state,
                          attrs=attrs)


def _seeds(value: Any, where: str) -> list[int]:
    """The `seeds` attribute, which must hold integers."""
    seeds = np.atleast_1d(np.asarray(value))
    if seeds.ndim != 1 or seeds.dtype.kind not in "iu":
        raise DatasetError(f"{where}: attribute 'seeds' must hold integers, not {value!r}")
    return [int(s) for s in seeds]
