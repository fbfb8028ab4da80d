"""`hyp train-classifiers`: subgoal classifiers (one CNN, or an ensemble) from HDF5 datasets.

All subgoals of a run are trained together as one `EnsembleCNN` of n_subgoals x k members.
Members share no parameters and the loss is a sum of per-subgoal terms, each touching only its
own members, and Adam is elementwise: so this computes what training each subgoal on its own
would compute (with the same batches), in one batched pass.

Per step, with a labeled batch x, y and (divdis, dbat) an unlabeled batch u:

    cnn, standard   loss = sum_s mean_j CE_w(member_sj(x), y_s)
    divdis          loss = sum_s [mean_j CE_w(member_sj(x), y_s) + diversity_weight * MI_s(u)
                                  + marginal_weight * R_s(u)]
    dbat            members are trained in turn (phase j trains member j of every subgoal):
                    loss = sum_s [CE_w(member_sj(x), y_s)
                                  + diversity_weight * mean_{i<j} A(member_sj(u), member_si(u))]

CE_w is cross-entropy on logits with balanced class weights; MI_s is `divdis_mutual_information`
over subgoal s's members; R_s is `divdis_marginal_kl` against the labeled class frequencies;
A is `dbat_disagreement`. Batch order comes from a generator seeded by (seed, phase, epoch),
so a resumed run draws the same batches as an uninterrupted one.
"""

from __future__ import annotations

import csv
import functools
import io
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hypcli.atomic import write_json, write_text
from hypcli.classifiers.config import ClassifierConfig
from hypcli.classifiers.losses import (balanced_class_weights, dbat_disagreement, divdis_marginal_kl,
                                       divdis_mutual_information, weighted_cross_entropy)
from hypcli.classifiers.model import EnsembleCNN, member_seed
from hypcli.classifiers.patches import PatchIndex
from hypcli.classifiers.run import (CHECKPOINT_FILE, CHECKPOINT_FORMAT, CONFIG_FILE, DATA_FILE,
                                    METRICS_FILE, MODEL_FILE, MODEL_FORMAT, PROVENANCE_FILE,
                                    RUN_FORMAT, RUN_SCHEMA_VERSION, RUN_WHAT, ClassifierRun,
                                    load_classifier_run, load_torch, member_names, read_config,
                                    read_run_record, save_torch, write_yaml)
from hypcli.errors import HypError
from hypcli.progress import OnProgress, progress_bar
from hypcli.provenance import sha256
from hypcli.runfolder import RunFolder


@dataclass
class TrainingData:
    """What training reads: labeled frames and labels, and unlabeled frames (never labels)."""

    observations: np.ndarray                   # (N, C, H, W) uint8
    labels: np.ndarray                         # (N, S) int8: 1, 0, or -1 unknown
    subgoals: tuple[str, ...]
    unlabeled: np.ndarray | None = None        # (U, C, H, W) uint8
    records: list[dict[str, Any]] = field(default_factory=list)  # the files they came from

    @property
    def obs_shape(self) -> tuple[int, ...]:
        return tuple(self.observations.shape[1:])


# -- datasets -> TrainingData ----------------------------------------------------------------

@functools.lru_cache(maxsize=8)
def _file_sha256(path: str, mtime_ns: int) -> str:
    """A dataset file's hash, computed once per version of the file (its mtime)."""
    return sha256(Path(path))


def file_record(ds: Any, used_as: str, num_samples: int | None = None, **subset: Any) -> dict[str, Any]:
    """data.json's record of a dataset file a run trains on; `num_samples` and `subset` (e.g.
    its rooms) where the run takes only part of the file."""
    path = Path(ds.path).resolve()
    return {"path": str(ds.path), "absolute_path": str(path),
            "sha256": _file_sha256(str(path), path.stat().st_mtime_ns), "used_as": used_as,
            "role": ds.role, "domain": ds.domain, "dataset_id": ds.dataset_id, "seeds": list(ds.seeds),
            **subset, "num_samples": len(ds) if num_samples is None else num_samples,
            "obs_shape": list(ds.observations.shape[1:])}


def parse_subgoals(text: str | Sequence[str], domain: str) -> tuple[str, ...]:
    """'all', one subgoal, or a comma-separated list -> subgoals of `domain`, in domain order."""
    from hypcli.data.schema import DOMAINS

    known = DOMAINS[domain].subgoals
    names = [s.strip() for s in (text.split(",") if isinstance(text, str) else text) if s.strip()]
    if not names:
        raise HypError("no subgoal given: use a name, a comma-separated list or 'all'")
    if names == ["all"]:
        return tuple(known)
    bad = [n for n in names if n not in known]
    if bad:
        raise HypError(f"unknown subgoal '{bad[0]}' for domain {domain} (known: {', '.join(known)}, "
                       f"or all)")
    return tuple(s for s in known if s in names)


def load_training_data(labeled: Sequence[Path], unlabeled: Sequence[Path], subgoal: str,
                       method: str) -> tuple[str, TrainingData]:
    """Open and check the input files; returns (domain, TrainingData).

    Each problem is a one-line HypError: a labeled file whose role is 'unlabeled', files of
    different domains or observation shapes, an unknown subgoal, a subgoal without positives or
    negatives in the labeled data, or a diversity method without unlabeled data. Of unlabeled
    files only the frames are kept: their labels are never read by training.
    """
    from hypcli.data.schema import open_dataset

    if not labeled:
        raise HypError("no labeled data: pass --labeled FILE (one or more)")
    if method in ("divdis", "dbat") and not unlabeled:
        raise HypError(f"method {method} needs unlabeled data: pass --unlabeled FILE")
    lab = [open_dataset(p) for p in labeled]
    for ds in lab:
        if ds.role != "labeled":
            raise HypError(f"{ds.path} is an unlabeled file (role '{ds.role}'): its labels are for "
                           f"evaluation only; pass it with --unlabeled or to eval-classifiers")
    unl = [open_dataset(p) for p in unlabeled] if method in ("divdis", "dbat") else []
    first = lab[0]
    for ds, kind in [(d, "labeled") for d in lab[1:]] + [(d, "unlabeled") for d in unl]:
        if ds.observations.shape[1:] != first.observations.shape[1:]:
            raise HypError(f"observation shapes differ: {first.path} has "
                           f"{tuple(first.observations.shape[1:])}, {kind} file {ds.path} has "
                           f"{tuple(ds.observations.shape[1:])}")
        if ds.domain != first.domain:
            raise HypError(f"domains differ: {first.path} is {first.domain}, {ds.path} is {ds.domain}")
    domain = first.domain
    subgoals = parse_subgoals(subgoal, domain)
    labels = np.stack([np.concatenate([ds.labels[s] for ds in lab]) for s in subgoals], axis=1)
    names = ", ".join(str(ds.path) for ds in lab)
    for i, s in enumerate(subgoals):
        pos, neg = int((labels[:, i] == 1).sum()), int((labels[:, i] == 0).sum())
        if pos == 0 or neg == 0:
            which = "positive" if pos == 0 else "negative"
            raise HypError(f"the labeled data ({names}) has no {which} examples of {s} "
                           f"({pos} positive, {neg} negative): a classifier cannot be trained "
                           f"for it; choose other subgoals with --subgoal")
    observations = np.concatenate([ds.observations for ds in lab]) if len(lab) > 1 \
        else first.observations
    unlabeled_obs = (np.concatenate([ds.observations for ds in unl]) if len(unl) > 1
                     else unl[0].observations) if unl else None
    records = [file_record(ds, "labeled") for ds in lab] + [file_record(ds, "unlabeled")
                                                             for ds in unl]
    for ds in unl:  # nothing below may see them
        ds.labels.clear()
    return domain, TrainingData(np.ascontiguousarray(observations), labels.astype(np.int8),
                                subgoals, None if unlabeled_obs is None else
                                np.ascontiguousarray(unlabeled_obs), records)


# -- the training loop ----------------------------------------------------------------------

"""Called after each epoch's checkpoint as (phase, epoch, metrics row)."""


def _tensorboard(folder: Path) -> Any:
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is optional
        return None
    return SummaryWriter(str(folder / "metrics.tb"))


def _metrics_csv(rows: list[dict[str, Any]]) -> str:
    columns: list[str] = []
    for row in rows:
        columns += [c for c in row if c not in columns]
    buf = io.StringIO()
    writer = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: (f"{v:.6g}" if isinstance(v, float) else v) for c, v in row.items()})
    return buf.getvalue()


def _model_record(model: EnsembleCNN, names: list[str]) -> dict[str, Any]:
    return {"format": MODEL_FORMAT, "schema_version": RUN_SCHEMA_VERSION, "arch": model.arch_name,
            "obs_shape": list(model.obs_shape), "members": model.members, "member_names": names,
            "state_dict": model.state_dict()}


def make_adam(params: Any, config: ClassifierConfig) -> torch.optim.Adam:
    """Adam with L2 regularisation as weight_decay; the fused kernel (on CPU since torch 2.4)
    where this torch has it, else the default implementation."""
    params = list(params)
    try:
        return torch.optim.Adam(params, lr=config.lr, weight_decay=config.l2, fused=True)
    except (RuntimeError, TypeError, ValueError):
        return torch.optim.Adam(params, lr=config.lr, weight_decay=config.l2)


class Trainer:
    """One run: builds the ensemble, steps through phases and epochs, checkpoints each epoch."""

    def __init__(self, config: ClassifierConfig, data: TrainingData) -> None:
        self.config, self.data = config, data
        self.subgoals = data.subgoals
        self.S, self.k = len(self.subgoals), config.k
        self.names = member_names(self.subgoals, self.k)
        self.seeds = [member_seed(config.seed, s, j) for s in self.subgoals for j in range(self.k)]
        self.model = EnsembleCNN(config.arch, data.obs_shape, self.S * self.k, self.seeds)
        self.obs = torch.from_numpy(data.observations)
        self.labels = torch.from_numpy(data.labels.astype(np.int64))
        self.unlabeled = None if data.unlabeled is None or not config.uses_unlabeled \
            else torch.from_numpy(data.unlabeled)
        weights = balanced_class_weights(data.labels) if config.class_weights == "balanced" \
            else np.ones((self.S, 2), dtype=np.float32)
        self.class_weights = torch.from_numpy(weights)
        known = data.labels >= 0
        positive = ((data.labels == 1) & known).sum(0) / np.maximum(known.sum(0), 1)
        self.label_prior = torch.from_numpy(np.stack([1 - positive, positive], -1).astype(np.float32))
        self.patches: PatchIndex | None = None
        if config.patch_lookup:
            arrays = [data.observations] if self.unlabeled is None else [data.observations, data.unlabeled]
            try:
                self.patches = PatchIndex.build(arrays, self.model.arch)
            except ValueError as exc:
                raise HypError(f"patch_lookup: {exc}; train without it (--no-patch-lookup)") from None
            self.patch_floats = self.patches.float_patches()
        self.phases = self.k if config.method == "dbat" else 1
        self.steps_per_epoch = -(-len(self.obs) // config.batch_size)
        # progress: which phase, how many epochs of it are done, the trainee of a dbat phase
        self.phase, self.epoch = 0, 0
        self.rows: list[dict[str, Any]] = []
        self.seconds = 0.0
        self.trainee: EnsembleCNN | None = None
        self.optimizer: torch.optim.Adam | None = None

    # members trained in a phase, as indices into the full ensemble
    def phase_members(self, phase: int) -> list[int]:
        if self.config.method != "dbat":
            return list(range(self.S * self.k))
        return [s * self.k + phase for s in range(self.S)]

    def _start_phase(self) -> None:
        if self.config.method == "dbat":
            idx = self.phase_members(self.phase)
            self.trainee = EnsembleCNN(self.config.arch, self.data.obs_shape, len(idx),
                                       [self.seeds[i] for i in idx])
            self.trainee.arch_name = self.config.arch
        else:
            self.trainee = self.model
        self.optimizer = make_adam(self.trainee.parameters(), self.config)

    def state(self) -> dict[str, Any]:
        return {"format": CHECKPOINT_FORMAT, "schema_version": RUN_SCHEMA_VERSION,
                "phase": self.phase, "epoch": self.epoch, "seconds": self.seconds,
                "model": self.model.state_dict(),
                "trainee": None if self.trainee is None or self.trainee is self.model
                else self.trainee.state_dict(),
                "optimizer": None if self.optimizer is None else self.optimizer.state_dict(),
                "rows": self.rows, "member_names": self.names}

    def load_state(self, obj: dict[str, Any], where: Path) -> None:
        if obj.get("member_names") != self.names:
            raise HypError(f"{where}: the checkpoint does not belong to this run (member names "
                           f"differ)")
        try:
            self._load_state(obj)
        except (KeyError, RuntimeError, TypeError, ValueError) as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else exc.__class__.__name__
            raise HypError(f"{where}: the checkpoint does not load ({first[:160]})") from None

    def _load_state(self, obj: dict[str, Any]) -> None:
        self.model.load_state_dict(obj["model"])
        self.phase, self.epoch = int(obj["phase"]), int(obj["epoch"])
        self.seconds, self.rows = float(obj["seconds"]), list(obj["rows"])
        self.trainee, self.optimizer = None, None
        if obj["optimizer"] is not None:
            self._start_phase()
            if obj["trainee"] is not None:
                assert self.trainee is not None
                self.trainee.load_state_dict(obj["trainee"])
            assert self.optimizer is not None
            self.optimizer.load_state_dict(obj["optimizer"])

    @property
    def done(self) -> bool:
        if self.config.method == "dbat":
            return self.phase >= self.phases
        return self.epoch >= self.config.epochs

    @property
    def total_steps(self) -> int:
        return self.phases * self.config.epochs * self.steps_per_epoch

    @property
    def steps_done(self) -> int:
        return (self.phase * self.config.epochs + self.epoch) * self.steps_per_epoch

    def _batches(self) -> tuple[np.ndarray, np.ndarray | None]:
        cfg = self.config
        rng = np.random.default_rng(np.random.SeedSequence([cfg.seed, self.phase, self.epoch]))
        order = rng.permutation(len(self.obs))
        if self.unlabeled is None:
            return order, None
        need = self.steps_per_epoch * cfg.unlabeled_batch_size
        u = len(self.unlabeled)
        uorder = np.concatenate([rng.permutation(u) for _ in range(-(-need // u))])[:need]
        return order, uorder.reshape(self.steps_per_epoch, cfg.unlabeled_batch_size)

    def run_epoch(self, on_step: Callable[[str], None]) -> dict[str, Any]:
        """One pass over the labeled data for the current phase; returns the metrics row."""
        if self.trainee is None:
            self._start_phase()
        assert self.trainee is not None and self.optimizer is not None
        cfg, S = self.config, self.S
        dbat = cfg.method == "dbat"
        k_train = 1 if dbat else self.k
        members = self.phase_members(self.phase)
        member_subgoal = torch.tensor([i // self.k for i in members])
        member_weights = self.class_weights[member_subgoal]
        previous = None
        if dbat and self.phase > 0:
            previous = self.model.select([s * self.k + j for s in range(S)
                                          for j in range(self.phase)]).eval()
        use_unlabeled = self.unlabeled is not None and (cfg.method == "divdis" or previous is not None)
        order, uorder = self._batches()
        self.trainee.train()
        self.trainee.dropout_generator = torch.Generator().manual_seed(int(np.random.SeedSequence(
            [cfg.seed, self.phase, self.epoch, 1]).generate_state(1)[0]))  # same on --resume
        sums = {"loss": 0.0, "ce": np.zeros(S), "div": np.zeros(S)}
        correct, seen = np.zeros(len(members)), np.zeros(len(members))
        start = time.perf_counter()
        for step in range(self.steps_per_epoch):
            idx = torch.from_numpy(order[step * cfg.batch_size:(step + 1) * cfg.batch_size])
            y, n = self.labels[idx][:, member_subgoal], len(idx)
            uidx = torch.from_numpy(uorder[step]) if use_unlabeled and uorder is not None else None
            if self.patches is not None:
                out = self.trainee.forward_patches(self.patch_floats, self.patches.batch([idx, uidx]))
            elif uidx is not None:
                assert self.unlabeled is not None
                out = self.trainee(torch.cat([self.obs[idx], self.unlabeled[uidx]]))
            else:
                out = self.trainee(self.obs[idx])
            logits, ulogits = out[:n], (out[n:] if uidx is not None else None)
            ce = weighted_cross_entropy(logits, y, member_weights).view(S, k_train).mean(1)
            div, reg = torch.zeros(S), torch.zeros(S)
            if ulogits is not None and cfg.method == "divdis":
                probs = ulogits.softmax(-1).view(len(ulogits), S, self.k, 2).transpose(0, 1)
                div = divdis_mutual_information(probs)
                if cfg.marginal_weight:
                    reg = divdis_marginal_kl(probs, self.label_prior)
            elif ulogits is not None and previous is not None:
                assert self.unlabeled is not None
                with torch.no_grad():
                    old = previous(self.unlabeled[uidx]).softmax(-1)[..., 1].view(len(ulogits), S, self.phase)
                div = dbat_disagreement(ulogits.softmax(-1)[..., 1], old)
            loss = ce.sum()
            if ulogits is not None:  # else both terms are 0: adding them changes nothing
                loss = loss + cfg.diversity_weight * div.sum() + cfg.marginal_weight * reg.sum()
            value = loss.item()
            if not math.isfinite(value):
                raise HypError(f"training diverged: the loss is {value} in epoch {self.epoch + 1}"
                               f"{f' of phase {self.phase}' if dbat else ''}, step {step + 1}; "
                               f"the run is not complete (lower --lr, --diversity-weight or --l2)")
            self.optimizer.zero_grad(set_to_none=True)
            loss.backward()
            self.optimizer.step()
            with torch.no_grad():
                known = y >= 0
                correct += ((logits.argmax(-1) == y) & known).sum(0).numpy()
                seen += known.sum(0).numpy()
            ce_values, div_values = ce.detach().numpy(), div.detach().numpy()
            sums["loss"] += value
            sums["ce"] += ce_values
            sums["div"] += div_values
            on_step(f"loss {value:.4f} ce {ce_values.mean():.4f} div {div_values.mean():.4g}")
        self.seconds += time.perf_counter() - start
        steps = self.steps_per_epoch
        row: dict[str, Any] = {"phase": self.phase, "epoch": self.epoch + 1,
                               "step": self.steps_done + steps, "seconds": round(self.seconds, 3),
                               "loss": sums["loss"] / steps, "ce": float(sums["ce"].mean() / steps),
                               "div": float(sums["div"].mean() / steps)}
        for s, name in enumerate(self.subgoals):
            row[f"ce/{name}"] = float(sums["ce"][s] / steps)
            row[f"div/{name}"] = float(sums["div"][s] / steps)
        for i, m in enumerate(members):
            row[f"train_acc/{self.names[m]}"] = float(correct[i] / max(seen[i], 1))
        self.rows.append(row)
        self.epoch += 1
        if dbat and self.epoch >= cfg.epochs:  # this member is trained: freeze it, start the next
            self.model.assign(members, self.trainee)
            self.phase, self.epoch = self.phase + 1, 0
            self.trainee, self.optimizer = None, None
        return row


# -- the run folder ---------------------------------------------------------------------------

def _run_fields(config: ClassifierConfig, data: TrainingData,
                trainer: Trainer | None = None) -> dict[str, Any]:
    """What run.json says of a classifier run beside its format, status, config and provenance."""
    record: dict[str, Any] = {
        "domain": config.domain, "method": config.method, "subgoals": list(data.subgoals),
        "k": config.k, "arch": config.arch, "obs_shape": list(data.obs_shape),
        "seed": config.seed, "epochs": config.epochs,
    }
    if trainer is not None:
        record["train_seconds"] = round(trainer.seconds, 3)
        record["torch_threads"] = torch.get_num_threads()
        if trainer.rows:
            last = trainer.rows[-1]
            record["final_metrics"] = {k: v for k, v in last.items()
                                       if k.startswith(("ce/", "div/", "train_acc/"))}
    return record


RESUMABLE_CHANGES = ("epochs", "threads", "preset")  # preset: only its values matter


def check_resume_config(recorded: ClassifierConfig, wanted: ClassifierConfig | None) -> ClassifierConfig:
    """The config to resume with: the recorded one, with a larger `epochs` or other `threads`
    where asked for; any other difference is an error."""
    if wanted is None:
        return recorded
    a, b = recorded.to_dict(), wanted.to_dict()
    diff = [k for k in a if a[k] != b[k] and k not in RESUMABLE_CHANGES]
    if diff:
        raise HypError(f"--resume: {diff[0]} is {b[diff[0]]!r} but the run was started with "
                       f"{a[diff[0]]!r}; drop the option or start a new run")
    if wanted.epochs != recorded.epochs and recorded.method == "dbat":
        raise HypError("--resume: dbat runs cannot change --epochs (members train in turn)")
    if wanted.epochs < recorded.epochs:
        raise HypError(f"--resume: --epochs {wanted.epochs} is fewer than the run's {recorded.epochs}")
    recorded.epochs, recorded.threads = wanted.epochs, wanted.threads
    return recorded.validate()


def check_resume_data(out: Path, data: TrainingData) -> None:
    """The files given to a resumed run must be the ones it started with (by content)."""
    import json

    try:
        recorded = json.loads((out / DATA_FILE).read_text()).get("datasets", [])
    except (OSError, ValueError):
        raise HypError(f"{out}: missing or unreadable {DATA_FILE}") from None
    have = sorted((r["used_as"], r["sha256"]) for r in recorded)
    now = sorted((r["used_as"], r["sha256"]) for r in data.records)
    if have != now:
        raise HypError(f"--resume: the datasets differ from those the run in {out} started with "
                       f"(compare {out / DATA_FILE})")


OPTIMIZER_COPIES = 4
"""Floats held per network weight in training: the weight, its gradient, Adam's two moments."""


def available_memory() -> int:
    """Bytes of memory this process may still take (MemAvailable; all of it where unknown)."""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_fits(config: ClassifierConfig, data: TrainingData) -> None:
    """Refuse an ensemble whose weights, gradients and Adam moments alone exceed the memory
    available, before anything is allocated or written (the network is sized on torch's
    meta device, which holds no data)."""
    with torch.device("meta"):
        one = EnsembleCNN(config.arch, data.obs_shape, 1)
    floats = sum(t.numel() for t in one.member_tensors())
    members = len(data.subgoals) * config.k
    needed = members * floats * 4 * OPTIMIZER_COPIES
    have = available_memory()
    if needed > have:
        raise HypError(f"{members:,} members ({config.k:,} x {len(data.subgoals)} subgoals) of the "
                       f"{config.arch} network need at least {needed:,} bytes "
                       f"({needed / 2**30:,.1f} GiB) for weights and optimizer state; "
                       f"{have / 2**30:,.1f} GiB are available")


def train_classifiers(config: ClassifierConfig, data: TrainingData, out: Path, *,
                      resume: bool = False, force: bool = False, show_progress: bool = True,
                      progress: OnProgress | None = None) -> ClassifierRun:
    """Train (or, with `resume`, continue) a run in folder `out` and return it, loaded.

    `config.subgoals` is set from `data`. With `resume`, `out` must hold a run started with
    the same config and data; it continues from its last epoch checkpoint, and the result is
    identical to an uninterrupted run's. `progress` is told of every finished (checkpointed)
    epoch. With `force`, an existing run in `out` is replaced only
    once the new one is complete. A non-finite loss stops training with a HypError and leaves
    the run marked "training".
    """
    out = Path(out)
    config.subgoals = tuple(data.subgoals)
    config.validate()
    check_fits(config, data)
    if resume:
        record = read_run_record(out)
        config = check_resume_config(read_config(out), config)
        if data.records:
            check_resume_data(out, data)
        if record.get("status") == "complete" and not (out / CHECKPOINT_FILE).is_file():
            raise HypError(f"{out}: the run is complete and has no checkpoint to continue from")
        run = RunFolder.resume(out, RUN_FORMAT, RUN_SCHEMA_VERSION, RUN_WHAT)
        run.write(config=config.to_dict())
        _fit(config, data, run, resume=True, show_progress=show_progress, progress=progress)
    else:
        with RunFolder.new(out, RUN_FORMAT, RUN_SCHEMA_VERSION, RUN_WHAT, config.to_dict(), force=force,
                           resumable=True) as run:
            write_yaml(run.path / CONFIG_FILE, config.to_dict())
            write_json(run.path / DATA_FILE, {"datasets": data.records})
            write_json(run.path / PROVENANCE_FILE, run.record["provenance"])
            run.write(**_run_fields(config, data))
            _fit(config, data, run, resume=False, show_progress=show_progress, progress=progress)
    return load_classifier_run(out)


def continue_training(config: ClassifierConfig, data: TrainingData, out: Path, *,
                      keep_checkpoint: bool = True, show_progress: bool = True,
                      progress: OnProgress | None = None) -> ClassifierRun:
    """The run of `config` in `out`, however far it got: reopened when complete, resumed from
    its checkpoint when it was cut short, else trained afresh (replacing what is there). A
    complete run of another config is a HypError. Without `keep_checkpoint` the resume
    checkpoint is deleted once the run is complete (the model stays)."""
    out = Path(out)
    config.subgoals = tuple(data.subgoals)
    status = None
    if out.is_dir():
        try:
            status = read_run_record(out).get("status")
        except HypError:
            status = None
    if status == "complete":
        run = load_classifier_run(out)
        recorded, wanted = run.config.to_dict(), config.to_dict()
        diff = [k for k in wanted if recorded.get(k) != wanted[k] and k not in RESUMABLE_CHANGES]
        if diff:
            raise HypError(f"{out} holds a {run.domain} {run.method} classifier run with {diff[0]} = "
                           f"{recorded.get(diff[0])!r}, this one is {config.domain} {config.method} with "
                           f"{wanted[diff[0]]!r}; delete the folder to retrain it")
    else:
        resume = status == "training" and (out / CHECKPOINT_FILE).is_file()
        run = train_classifiers(config, data, out, resume=resume, force=not resume,
                                show_progress=show_progress, progress=progress)
    if not keep_checkpoint:
        checkpoint = out / CHECKPOINT_FILE
        checkpoint.unlink(missing_ok=True)
        if checkpoint.parent.is_dir() and not any(checkpoint.parent.iterdir()):
            checkpoint.parent.rmdir()
    return run


def _fit(config: ClassifierConfig, data: TrainingData, run: RunFolder, *, resume: bool,
         show_progress: bool, progress: OnProgress | None) -> None:
    """Train in `run`'s folder (from its checkpoint when resuming) and mark it complete."""
    out = run.path
    if config.threads:
        torch.set_num_threads(config.threads)
    trainer = Trainer(config, data)
    if resume and (out / CHECKPOINT_FILE).is_file():
        checkpoint = out / CHECKPOINT_FILE
        trainer.load_state(load_torch(checkpoint, CHECKPOINT_FORMAT), checkpoint)
        write_yaml(out / CONFIG_FILE, config.to_dict())
        run.write(**_run_fields(config, data, trainer))
    writer = _tensorboard(out)
    try:
        with progress_bar(show_progress) as bar:
            task = bar.add_task(f"{config.method} x{config.k} {len(data.subgoals)} subgoal(s)",
                                total=trainer.total_steps, completed=trainer.steps_done)

            def on_step(info: str) -> None:
                bar.update(task, advance=1, info=f"p{trainer.phase} e{trainer.epoch + 1} {info}"
                           if trainer.phases > 1 else f"e{trainer.epoch + 1} {info}")

            while not trainer.done:
                phase = trainer.phase
                row = trainer.run_epoch(on_step)
                save_torch(out / CHECKPOINT_FILE, trainer.state())
                write_text(out / METRICS_FILE, _metrics_csv(trainer.rows))
                if writer is not None:
                    for key, value in row.items():
                        if isinstance(value, float):
                            writer.add_scalar(key, value, row["step"])
                    writer.flush()
                if progress is not None:
                    progress(1, f"phase {phase} epoch {int(row['epoch'])}")
    finally:
        if writer is not None:
            writer.close()
    save_torch(out / MODEL_FILE, _model_record(trainer.model, trainer.names))
    run.complete(**_run_fields(config, data, trainer))
