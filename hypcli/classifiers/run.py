"""The classifier run folder, and the one loader every later stage uses.

A run folder holds:

    run.json           format marker, schema version, status (training | complete), summary
    config.yaml        the resolved ClassifierConfig
    data.json          the input datasets: paths, sha256, role, domain, sizes
    provenance.json    versions, git commit, host, time
    metrics.csv        one row per epoch (and metrics.tb/ when TensorBoard is installed)
    checkpoints/last.pt  the last finished epoch: model, optimizer, progress (for --resume)
    model.pt           the finished ensemble, written once training completes

Every file is written under a temporary name and renamed into place, so a crash or Ctrl-C never
leaves a half-written checkpoint, model or record.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from hypcli.atomic import atomic_path, write_text
from hypcli.classifiers.config import ClassifierConfig
from hypcli.classifiers.model import ARCHS, EnsembleCNN
from hypcli.errors import HypError
from hypcli.runfolder import RunFolder, load_torch_file

RUN_FORMAT = "hypcli.classifiers.run"
MODEL_FORMAT = "hypcli.classifiers.model"
CHECKPOINT_FORMAT = "hypcli.classifiers.checkpoint"
RUN_SCHEMA_VERSION = 1
RUN_WHAT = "hypcli classifier run"

RUN_FILE, CONFIG_FILE, DATA_FILE, PROVENANCE_FILE = "run.json", "config.yaml", "data.json", \
    "provenance.json"
METRICS_FILE, MODEL_FILE, CHECKPOINT_FILE = "metrics.csv", "model.pt", "checkpoints/last.pt"
INFERENCE_BATCH = 64  # frames per forward pass: activations of all members stay in cache


# -- atomic writes ----------------------------------------------------------------------------

def write_yaml(path: Path, record: Any) -> None:
    write_text(path, yaml.safe_dump(record, sort_keys=False))


def save_torch(path: Path, obj: Any) -> None:
    with atomic_path(path) as tmp:
        torch.save(obj, tmp)


# -- reading --------------------------------------------------------------------------------

def load_torch(path: Path, expected_format: str) -> dict[str, Any]:
    """A hypcli torch file of `expected_format`; one-line HypError for anything else."""
    obj = load_torch_file(path, "a hypcli classifier file")
    if not isinstance(obj, dict) or obj.get("format") != expected_format:
        raise HypError(f"{path}: not a hypcli classifier file (format "
                       f"{obj.get('format') if isinstance(obj, dict) else type(obj).__name__!r}, "
                       f"expected {expected_format})")
    if obj.get("schema_version") != RUN_SCHEMA_VERSION:
        raise HypError(f"{path}: schema version {obj.get('schema_version')}, this hypcli reads "
                       f"version {RUN_SCHEMA_VERSION}")
    return obj


def read_run_record(folder: Path) -> dict[str, Any]:
    """run.json of a classifier run folder, checked for format and schema version."""
    record_path = folder / RUN_FILE
    if not folder.exists():
        raise HypError(f"{folder}: no such classifier run")
    if not record_path.is_file():
        raise HypError(f"{folder}: not a classifier run (no {RUN_FILE})")
    return RunFolder(folder, RUN_FORMAT, RUN_SCHEMA_VERSION, RUN_WHAT).read()


def read_config(folder: Path) -> ClassifierConfig:
    try:
        record = yaml.safe_load((folder / CONFIG_FILE).read_text())
    except (OSError, yaml.YAMLError):
        raise HypError(f"{folder}: missing or unreadable {CONFIG_FILE}") from None
    return ClassifierConfig.from_dict(record, str(folder / CONFIG_FILE)).validate()


def member_names(subgoals: tuple[str, ...], k: int) -> list[str]:
    return [f"{s}/{j}" for s in subgoals for j in range(k)]


class ClassifierRun:
    """A finished classifier run: k members per subgoal, all evaluated in one batched pass.

    `predict(obs, subgoal)` -> (N, k) float32 probabilities that the subgoal holds;
    `predict_all(obs)` -> {subgoal: (N, k)} from a single forward pass of all members.
    Observations are uint8 (N, C, H, W) frames of the shape the run was trained on.
    """

    def __init__(self, path: Path, record: dict[str, Any], config: ClassifierConfig,
                 model: EnsembleCNN) -> None:
        self.path = path
        self.record = record
        self.config = config
        self.model = model.eval()
        self.domain: str = str(record["domain"])
        self.method: str = str(record["method"])
        self.subgoals: tuple[str, ...] = tuple(record["subgoals"])
        self.k: int = int(record["k"])
        self.obs_shape: tuple[int, ...] = tuple(model.obs_shape)
        self._single: dict[str, EnsembleCNN] = {}

    def __repr__(self) -> str:
        return (f"ClassifierRun({str(self.path)!r}, domain={self.domain}, method={self.method}, "
                f"subgoals={len(self.subgoals)}, k={self.k})")

    @property
    def member_names(self) -> list[str]:
        return member_names(self.subgoals, self.k)

    def _check(self, obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs)
        if obs.ndim == len(self.obs_shape):
            obs = obs[None]
        if obs.dtype != np.uint8:
            raise HypError(f"observations are {obs.dtype}; classifiers take uint8 frames")
        if tuple(obs.shape[1:]) != self.obs_shape:
            raise HypError(f"observations have shape {tuple(obs.shape)}, this run takes "
                           f"(N, {', '.join(map(str, self.obs_shape))})")
        return np.ascontiguousarray(obs)

    def _subgoal_index(self, subgoal: str) -> int:
        if subgoal not in self.subgoals:
            raise HypError(f"the classifier run has no subgoal '{subgoal}' "
                           f"(it has {', '.join(self.subgoals)})")
        return self.subgoals.index(subgoal)

    @staticmethod
    def _probabilities(model: EnsembleCNN, obs: np.ndarray) -> np.ndarray:
        out = np.empty((len(obs), model.members), dtype=np.float32)
        with torch.inference_mode():
            for lo in range(0, len(obs), INFERENCE_BATCH):
                batch = torch.from_numpy(obs[lo:lo + INFERENCE_BATCH])
                out[lo:lo + len(batch)] = model(batch).softmax(-1)[..., 1].numpy()
        return out

    def predict(self, obs_uint8: np.ndarray, subgoal: str) -> np.ndarray:
        """(N, k) probabilities that `subgoal` holds, one column per member."""
        s = self._subgoal_index(subgoal)
        obs = self._check(obs_uint8)
        if len(self.subgoals) == 1:
            return self._probabilities(self.model, obs)
        if subgoal not in self._single:
            self._single[subgoal] = self.model.select(range(s * self.k, (s + 1) * self.k)).eval()
        return self._probabilities(self._single[subgoal], obs)

    def predict_members(self, obs_uint8: np.ndarray) -> np.ndarray:
        """(N, n_subgoals, k) probabilities of every member of every subgoal, in one pass."""
        obs = self._check(obs_uint8)
        return self._probabilities(self.model, obs).reshape(len(obs), len(self.subgoals), self.k)

    def predict_all(self, obs_uint8: np.ndarray) -> dict[str, np.ndarray]:
        """{subgoal: (N, k) probabilities}, all members of all subgoals batched together."""
        table = self.predict_members(obs_uint8)
        return {s: np.ascontiguousarray(table[:, i]) for i, s in enumerate(self.subgoals)}

    def data_records(self) -> list[dict[str, Any]]:
        """The input datasets recorded in data.json (empty when trained from arrays)."""
        try:
            return list(json.loads((self.path / DATA_FILE).read_text()).get("datasets", []))
        except (OSError, json.JSONDecodeError):
            return []


def model_from_state(obj: dict[str, Any], where: Path) -> EnsembleCNN:
    """The ensemble stored in a model.pt (or checkpoint) record."""
    try:
        arch = str(obj["arch"])
        if arch not in ARCHS:
            raise HypError(f"{where}: unknown arch '{arch}'")
        model = EnsembleCNN(arch, tuple(obj["obs_shape"]), int(obj["members"]))
        model.load_state_dict(obj["state_dict"])
    except HypError:
        raise
    except (KeyError, RuntimeError, ValueError, TypeError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else exc.__class__.__name__
        raise HypError(f"{where}: the stored ensemble does not load ({first[:160]})") from None
    return model


def load_classifier_run(path: str | Path) -> ClassifierRun:
    """Open and validate a finished classifier run folder (or its model.pt).

    Raises HypError with one line for a missing folder, a folder that is not a hypcli
    classifier run, another schema version, an unfinished run, or a damaged model file.
    """
    path = Path(path)
    if path.is_file() and path.name == MODEL_FILE:
        path = path.parent
    record = read_run_record(path)
    if record.get("status") != "complete":
        raise HypError(f"{path}: training has not finished (status {record.get('status')!r}); "
                       f"continue it with `hyp train-classifiers --resume --out {path}`")
    config = read_config(path)
    obj = load_torch(path / MODEL_FILE, MODEL_FORMAT)
    model = model_from_state(obj, path / MODEL_FILE)
    k, subgoals = record.get("k"), record.get("subgoals")
    stated = {"domain": record.get("domain"), "method": record.get("method"), "k": k,
              "subgoals": tuple(subgoals) if isinstance(subgoals, list) else subgoals}
    held = {"domain": config.domain, "method": config.method, "k": config.k,
            "subgoals": config.subgoals}
    wrong = next((name for name in held if stated[name] != held[name] or
                  type(stated[name]) is not type(held[name])), None)
    if wrong is not None:
        raise HypError(f"{path}: {RUN_FILE} says {wrong} {stated[wrong]!r} but {CONFIG_FILE} "
                       f"says {held[wrong]!r}; the run is damaged")
    subgoals = tuple(subgoals)
    if model.members != len(subgoals) * k:
        raise HypError(f"{path}: {MODEL_FILE} holds {model.members} members, run.json expects "
                       f"{len(subgoals)} subgoals x {k}")
    if list(obj.get("member_names", [])) != member_names(subgoals, k):
        raise HypError(f"{path}: {MODEL_FILE} does not belong to this run (member names differ)")
    if not all(bool(torch.isfinite(t).all()) for t in model.state_dict().values()):
        raise HypError(f"{path}: {MODEL_FILE} holds non-finite weights (training diverged); "
                       f"train the run again with other settings")
    return ClassifierRun(path, record, config, model)
