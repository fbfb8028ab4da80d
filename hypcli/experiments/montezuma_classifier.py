"""The paper's classifier experiment on Montezuma's Revenge (Algorithm 2, Figure 2).

Labeled rooms are added step by step, by default in the authors' `PAPER_ROOM_STEPS` (room 1;
then 2 and 6; 0, 4 and 10; ...: each step one new room with ladder bases and the rooms around
it, see hypcli.envs.ladders); `rooms` may give any other order, one room or a group per step.
After each step the methods (cnn, standard, divdis, and D-BAT on request) are retrained from
scratch on the labeled states of the rooms added so far; divdis and D-BAT also see unlabeled
states of every room not in the training set, rooms without ladders included. Each run is
then scored on a separately collected labeled set of ALL ladder rooms, including those trained
on, and the best member's accuracy and balanced accuracy are recorded per method, seed and
step. `room_counts` restricts the steps trained (a diversity study needs only 1 and 7).

Three datasets are collected once per run folder (and reused): `data/train.h5` (the rooms of
the order, collection seed 0), `data/eval.h5` (every ladder room, seed 1: other placements and
walks) and `data/unlabeled.h5` (all 24 rooms, seed 2; its labels are never read for training).

Run folder:

    run.json                 format marker, schema version, status, config (the settings), provenance
    data/*.h5                the three datasets
    classifiers/<cell>/      one classifier run per cell (`hyp train-classifiers` layout; the
                             resume checkpoint is removed once the cell is scored)
    cells/<cell>.json        one finished cell: its scores (a cell is never redone)
    results.csv, results.json   every cell of the requested grid, plus mean and std over seeds
    figure2.png              best-member accuracy against the number of training rooms
"""

from __future__ import annotations

import json
import math
import tempfile
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from hypcli.atomic import write_csv, write_json
from hypcli.data.collect_montezuma import MontezumaCollectConfig, collect_montezuma, max_states
from hypcli.data.schema import SubgoalDataset, open_dataset
from hypcli.envs.ladders import BASE_ROOMS, LADDER_ROOMS, PAPER_ROOM_STEPS
from hypcli.envs.montezuma import NUM_ROOMS, check_room
from hypcli.errors import HypError, known
from hypcli.progress import OnProgress, bar_progress, console, format_seconds, progress_bar
from hypcli.provenance import provenance
from hypcli.runfolder import RunFolder

EXPERIMENT_FORMAT = "hypcli.experiments.montezuma_classifier"
EXPERIMENT_VERSION = 3
WHAT = "`hyp montezuma-classifier` run folder"
SUBGOAL = "ClimbDownLadder"
EXPERIMENT_METHODS = ("cnn", "standard", "divdis", "dbat")
DEFAULT_METHODS = ("cnn", "standard", "divdis")
UNLABELED_METHODS = ("divdis", "dbat")  # the methods that train on unlabeled states
TRAIN_SEED, EVAL_SEED, UNLABELED_SEED = 0, 1, 2  # collection seeds of the three datasets
THRESHOLD = 0.5  # a member says "at a ladder base" when its probability exceeds this
COLLECT_RATE = 900.0  # states/s of `collect_montezuma` on a 2-core machine, for the estimate


@dataclass(frozen=True)
class Collection:
    """How densely `hyp collect montezuma` samples each room (see MontezumaCollectConfig)."""

    offset: int = 14
    placement_steps: int = 6
    explore_episodes: int = 16
    explore_steps: int = 40


@dataclass(frozen=True)
class Scale:
    """Everything a scale fixes: network, training length and the density of the datasets.

    Training length is `epochs` passes over the labeled data or, with `steps`, about that many
    gradient steps per cell (ceil(steps / steps per epoch) epochs), so every room count gets
    the same number of updates. Learning rate 5e-4, diversity weight 3e-4, L2 5e-4, 6 members
    and batch size 64 always come from the Montezuma preset (the paper's values).
    """

    arch: str
    epochs: int | None
    steps: int | None
    train: Collection
    eval: Collection
    unlabeled: Collection

    def cell_epochs(self, train_states: int, batch_size: int) -> int:
        if self.epochs is not None:
            return self.epochs
        assert self.steps is not None
        return max(1, -(-self.steps // -(-train_states // batch_size)))


SCALES: dict[str, Scale] = {
    # The paper's networks (Nature-DQN CNN), the authors' 130 epochs per step, the full
    # collection.
    "paper": Scale(arch="nature", epochs=130, steps=None, train=Collection(), eval=Collection(),
                   unlabeled=Collection()),
    # ~10 minutes on 2 shared CPU cores: the small CNN, 60 gradient steps per cell (about 9
    # epochs of one room, 3 of seven), and sparser data in every room.
    "demo": Scale(arch="small", epochs=None, steps=60,
                  train=Collection(offset=6, placement_steps=3, explore_episodes=4, explore_steps=25),
                  eval=Collection(offset=6, placement_steps=2, explore_episodes=3, explore_steps=20),
                  unlabeled=Collection(offset=4, placement_steps=2, explore_episodes=4,
                                       explore_steps=20)),
    # The diversity study: the demo's network and data, 5x its training (300 gradient steps
    # per cell), so that one room is learned at all.
    "study": Scale(arch="small", epochs=None, steps=300,
                   train=Collection(offset=6, placement_steps=3, explore_episodes=4, explore_steps=25),
                   eval=Collection(offset=6, placement_steps=2, explore_episodes=3, explore_steps=20),
                   unlabeled=Collection(offset=4, placement_steps=2, explore_episodes=4,
                                        explore_steps=20)),
}


@dataclass
class MontezumaClassifierConfig:
    """One classifier experiment (Figure 2): a scale, the seeds and methods, the room steps, a
    folder. `epochs`, `arch`, `members` and the two weights override the scale and the preset."""

    out: Path = Path("runs/montezuma-classifier")
    """Run folder (resumed if it exists)."""
    scale: str = "demo"
    """demo (~10 min on 2 CPU cores), study (the diversity study's) or paper."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """Classifier seeds."""
    methods: tuple[str, ...] = DEFAULT_METHODS
    """Methods, a subset of cnn, standard, divdis and dbat."""
    rooms: tuple[int | tuple[int, ...], ...] = PAPER_ROOM_STEPS
    """Labeled rooms in the order they are added, one room or a group of rooms per step ('+'
    joins the rooms of one step: 1,2+6,0+4+10)."""
    room_counts: tuple[int, ...] | None = None
    """Train only after these numbers of steps, e.g. 1,7."""
    epochs: int | None = None
    """Fixed epochs per cell, overriding the scale's."""
    arch: str | None = None
    """Network, overriding the scale's (see hypcli/classifiers/model.py ARCHS)."""
    members: int | None = None
    """Members per ensemble, overriding the preset's 6."""
    diversity_weight: float | None = None
    """Weight of the DivDis (or D-BAT) diversity term, overriding the preset's 3e-4."""
    marginal_weight: float | None = None
    """Weight of DivDis's marginal regulariser, overriding the preset's 0."""
    threads: int = 1
    """torch threads."""
    force: bool = False
    """Discard the run in the folder and start over."""
    show_progress: bool = True
    """Show progress bars."""

    def room_steps(self) -> tuple[tuple[int, ...], ...]:
        """`rooms` as one tuple of rooms per step."""
        return tuple(tuple(r) if isinstance(r, (list, tuple)) else (r,) for r in self.rooms)

    def counts(self) -> tuple[int, ...]:
        """The numbers of steps after which the methods are trained."""
        return tuple(self.room_counts) if self.room_counts else tuple(range(1, len(self.rooms) + 1))

    def resolved_scale(self) -> Scale:
        scale = known(SCALES, self.scale, "scale")
        if self.epochs is not None:
            scale = replace(scale, epochs=self.epochs, steps=None)
        return replace(scale, arch=self.arch or scale.arch)


def check_config(config: MontezumaClassifierConfig) -> MontezumaClassifierConfig:
    """Validate every field; bad input raises a one-line HypError."""
    config.resolved_scale()
    steps = tuple(tuple(check_room(r) for r in step) for step in config.room_steps())
    if not steps or not all(steps):
        raise HypError("no rooms given" if not steps else "a room step names no room")
    rooms = tuple(r for step in steps for r in step)
    for room in rooms:
        if room not in LADDER_ROOMS:
            raise HypError(f"room {room} has no ladder, so it cannot give labeled ClimbDownLadder "
                           f"data (ladder rooms: {', '.join(map(str, LADDER_ROOMS))})")
    if len(set(rooms)) != len(rooms):
        raise HypError(f"room order {','.join(map(str, rooms))} names a room twice")
    if not set(steps[0]) & set(BASE_ROOMS):
        raise HypError(f"the first step ({'+'.join(map(str, steps[0]))}) has no ladder base, so it "
                       f"gives no positives; start with one of {', '.join(map(str, BASE_ROOMS))}")
    counts = config.counts()
    if any(not isinstance(n, int) or not 1 <= n <= len(steps) for n in counts) \
            or len(set(counts)) != len(counts):
        raise HypError(f"room counts {','.join(map(str, counts))}: give distinct step counts "
                       f"from 1 to {len(steps)}")
    for name in ("diversity_weight", "marginal_weight"):
        value = getattr(config, name)
        if value is not None and (not isinstance(value, (int, float)) or not math.isfinite(value)
                                  or value < 0):
            raise HypError(f"{name} must be a finite number >= 0, not {value!r}")
    if not config.methods:
        raise HypError("no methods given")
    for method in config.methods:
        if method not in EXPERIMENT_METHODS:
            raise HypError(f"unknown method '{method}' for this experiment "
                           f"(known: {', '.join(EXPERIMENT_METHODS)})")
    if not config.seeds or any(not isinstance(s, int) or s < 0 for s in config.seeds):
        raise HypError("seeds must be non-negative integers")
    for name in ("epochs", "members"):
        value = getattr(config, name)
        if value is not None and (not isinstance(value, int) or value < 1):
            raise HypError(f"{name} must be a positive integer, not {value!r}")
    if config.members == 1 and set(config.methods) - {"cnn"}:
        raise HypError("ensembles need at least 2 members")
    if config.threads < 1:
        raise HypError("threads must be a positive integer")
    config.rooms = tuple(step[0] if len(step) == 1 else step for step in steps)
    config.room_counts = tuple(sorted(counts)) if config.room_counts else None
    config.seeds = tuple(dict.fromkeys(config.seeds))
    config.methods = tuple(m for m in EXPERIMENT_METHODS if m in config.methods)
    return config


def settings(config: MontezumaClassifierConfig) -> dict[str, Any]:
    """What decides every cell's result; a run folder serves only one set of settings.

    Seeds, methods and threads may change between invocations on the same folder.
    """
    scale = config.resolved_scale()
    classifier = _classifier_config(config, "divdis", 0, 1).to_dict()
    for key in ("method", "seed", "subgoals", "threads", "epochs"):
        classifier.pop(key)
    return {"scale": config.scale, "rooms": [list(step) for step in config.room_steps()],
            "room_counts": list(config.counts()), "eval_rooms": list(LADDER_ROOMS),
            "classifier": classifier, "epochs": scale.epochs, "steps": scale.steps,
            "threshold": THRESHOLD,
            "collection": {"train": {**asdict(scale.train), "seed": TRAIN_SEED},
                           "eval": {**asdict(scale.eval), "seed": EVAL_SEED},
                           "unlabeled": {**asdict(scale.unlabeled), "seed": UNLABELED_SEED}}}


def _classifier_config(config: MontezumaClassifierConfig, method: str, seed: int,
                       epochs: int) -> Any:
    """The Montezuma preset with this experiment's method, seed, arch, epochs and members."""
    from hypcli.classifiers import resolve_config

    return resolve_config("montezuma", method=method, seed=seed, arch=config.resolved_scale().arch,
                          epochs=epochs, members=config.members, threads=config.threads,
                          diversity_weight=config.diversity_weight,
                          marginal_weight=config.marginal_weight, subgoals=(SUBGOAL,))


# -- data -----------------------------------------------------------------------------------

def _datasets(config: MontezumaClassifierConfig) -> dict[str, tuple[list[int], bool, Collection, int]]:
    """name -> (rooms, unlabeled, density, collection seed) of the three datasets."""
    scale = config.resolved_scale()
    rooms = [r for step in config.room_steps() for r in step]
    return {"train": (rooms, False, scale.train, TRAIN_SEED),
            "eval": (list(LADDER_ROOMS), False, scale.eval, EVAL_SEED),
            "unlabeled": (list(range(NUM_ROOMS)), True, scale.unlabeled, UNLABELED_SEED)}


def _collect_config(path: Path, rooms: list[int], unlabeled: bool, density: Collection,
                    seed: int) -> MontezumaCollectConfig:
    return MontezumaCollectConfig(rooms=rooms, out=path, unlabeled=unlabeled, seed=seed,
                                  **asdict(density))


def dataset_states(config: MontezumaClassifierConfig) -> dict[str, int]:
    """The most states the collection of each of the three datasets yields (for estimates)."""
    return {name: max_states(rooms, _collect_config(Path(config.out) / "data" / f"{name}.h5", rooms,
                                                    unlabeled, density, seed))
            for name, (rooms, unlabeled, density, seed) in _datasets(config).items()}


def collect_data(config: MontezumaClassifierConfig,
                 load_observations: bool = True) -> dict[str, SubgoalDataset]:
    """The three datasets of the run folder, collected where missing, checked where present."""
    folder = Path(config.out) / "data"
    found: dict[str, SubgoalDataset] = {}
    for name, (rooms, unlabeled, density, seed) in _datasets(config).items():
        path = folder / f"{name}.h5"
        wanted = _collect_config(path, rooms, unlabeled, density, seed)
        if not path.is_file():
            collect_montezuma(wanted, show_progress=config.show_progress)
        ds = open_dataset(path, load_observations=load_observations)
        recorded = json.loads(ds.attrs.get("collection_config", "{}"))
        for key in ("rooms", "unlabeled", "seed", *asdict(density)):
            if recorded.get(key) != getattr(wanted, key):
                raise HypError(f"{path} was collected with {key} = {recorded.get(key)!r}, this run "
                               f"needs {getattr(wanted, key)!r}; delete the file or pass --force")
        if ds.domain != "montezuma":
            raise HypError(f"{path} is a {ds.domain} dataset, expected montezuma")
        found[name] = ds
    return found


def training_data(data: dict[str, SubgoalDataset], rooms: list[int], method: str) -> Any:
    """The labeled states of `rooms`, and (divdis, dbat) the unlabeled states of every other
    room, rooms without ladders included."""
    from hypcli.classifiers import TrainingData
    from hypcli.classifiers.train import file_record

    train = data["train"]
    pick = np.isin(train.state["room"], rooms)
    labels = train.labels[SUBGOAL][pick]
    if not (labels == 1).any() or not (labels == 0).any():
        raise HypError(f"rooms {','.join(map(str, rooms))} gave {int((labels == 1).sum())} positive "
                       f"and {int((labels == 0).sum())} negative states: cannot train on them")
    records = [file_record(train, "labeled", int(pick.sum()), rooms=rooms)]
    unlabeled = None
    if method in UNLABELED_METHODS:
        unl = data["unlabeled"]
        others = sorted(set(range(NUM_ROOMS)) - set(rooms))
        upick = np.isin(unl.state["room"], others)
        unlabeled = np.ascontiguousarray(unl.observations[upick])
        records.append(file_record(unl, "unlabeled", int(upick.sum()), rooms=others))
    return TrainingData(np.ascontiguousarray(train.observations[pick]),
                        labels[:, None].astype(np.int8), (SUBGOAL,), unlabeled, records)


# -- scoring --------------------------------------------------------------------------------

def member_scores(prob: np.ndarray, truth: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per member (columns of `prob`, (N, k)): accuracy and balanced accuracy at THRESHOLD
    (`hypcli.classifiers.evaluate.binary_metrics`; balanced accuracy is the mean of the
    true-positive and true-negative rates, with one class absent the rate of the class present)."""
    from hypcli.classifiers.evaluate import binary_metrics

    labels = truth.astype(np.int8)
    metrics = [binary_metrics(prob[:, m], labels, THRESHOLD) for m in range(prob.shape[1])]
    return (np.array([m["accuracy"] for m in metrics], dtype=float),
            np.array([m["balanced_accuracy"] for m in metrics], dtype=float))


def score_run(run: Any, eval_data: SubgoalDataset, train_rooms: list[int]) -> dict[str, Any]:
    """Score every member of a ClimbDownLadder classifier run on `eval_data`.

    The best member is the one of highest balanced accuracy on all ladder rooms (its plain
    accuracy is reported too, and so is the highest plain accuracy of any member). A run for
    another domain, or without ClimbDownLadder, is a one-line HypError.
    """
    if run.domain != "montezuma":
        raise HypError(f"{run.path}: a classifier run for domain {run.domain}, this experiment "
                       f"needs montezuma ({SUBGOAL})")
    prob = run.predict(eval_data.observations, SUBGOAL)
    truth = eval_data.labels[SUBGOAL] == 1
    room = eval_data.state["room"]
    accuracy, balanced = member_scores(prob, truth)
    best = int(np.argmax(balanced))
    unseen = ~np.isin(room, train_rooms)
    unseen_acc, unseen_bal = member_scores(prob[unseen], truth[unseen]) if unseen.any() \
        else (np.full(prob.shape[1], np.nan), np.full(prob.shape[1], np.nan))
    per_room = {}
    for r in np.unique(room):
        here = room == r
        per_room[str(int(r))] = float(((prob[here, best] > THRESHOLD) == truth[here]).mean())
    return {"best_member": best, "best_balanced_accuracy": float(balanced[best]),
            "best_member_accuracy": float(accuracy[best]),
            "best_accuracy": float(accuracy.max()), "best_accuracy_member": int(np.argmax(accuracy)),
            "mean_member_balanced_accuracy": float(balanced.mean()),
            "unseen_best_balanced_accuracy": float(unseen_bal[best]),
            "unseen_max_balanced_accuracy": float(np.nanmax(unseen_bal)) if unseen.any() else math.nan,
            "member_accuracy": [float(a) for a in accuracy],
            "member_balanced_accuracy": [float(b) for b in balanced],
            "member_unseen_balanced_accuracy": [float(b) for b in unseen_bal],
            "best_member_room_accuracy": per_room,
            "eval_states": int(len(truth)), "eval_positives": int(truth.sum()),
            "eval_unseen_states": int(unseen.sum())}


# -- cells ----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Cell:
    """One training run: a method and seed on the rooms of the first `n_rooms` steps."""

    method: str
    seed: int
    n_rooms: int
    rooms: tuple[int, ...]
    added: tuple[int, ...]

    @property
    def key(self) -> str:
        return f"n{self.n_rooms}-{self.method}-s{self.seed}"


def grid(config: MontezumaClassifierConfig) -> list[Cell]:
    """Every cell, step count outermost (so a partial run has whole step counts first)."""
    steps = config.room_steps()
    return [Cell(method, seed, n, tuple(r for step in steps[:n] for r in step), steps[n - 1])
            for n in config.counts() for seed in config.seeds for method in config.methods]


@dataclass
class Estimate:
    """Seconds per training step and per epoch (checkpoint and setup), per method, and per
    scored frame, measured on this machine just before the run."""

    step: dict[str, float] = field(default_factory=dict)
    epoch: dict[str, float] = field(default_factory=dict)
    frame: dict[str, float] = field(default_factory=dict)

    def cell_seconds(self, method: str, epochs: int, steps: int, eval_frames: int) -> float:
        return epochs * (steps * self.step[method] + self.epoch[method]) \
            + eval_frames * self.frame[method]


def calibrate(config: MontezumaClassifierConfig, data: dict[str, SubgoalDataset]) -> Estimate:
    """Time two 3-step epochs per method on this machine's current load."""
    from hypcli.classifiers import TrainingData, train_classifiers

    est = Estimate()
    train, unl = data["train"], data["unlabeled"]
    batch = _classifier_config(config, "cnn", 0, 2).batch_size
    n = min(len(train), 3 * batch)
    order = np.argsort(train.labels[SUBGOAL] != 1, kind="stable")[:n]  # positives first
    with tempfile.TemporaryDirectory(prefix="hyp-calibrate-") as tmp:
        for method in config.methods:
            cfg = _classifier_config(config, method, 0, 2)
            sample = TrainingData(train.observations[order], train.labels[SUBGOAL][order][:, None],
                                  (SUBGOAL,), unl.observations[:cfg.unlabeled_batch_size]
                                  if method in UNLABELED_METHODS else None)
            start = time.perf_counter()
            run = train_classifiers(cfg, sample, Path(tmp) / method, show_progress=False)
            total = time.perf_counter() - start
            steps = 2 * -(-n // cfg.batch_size)
            loop = float(run.record["train_seconds"])
            est.step[method] = loop / steps
            est.epoch[method] = max(total - loop, 0.0) / 2
            frames = train.observations[:256]
            start = time.perf_counter()
            run.predict(frames, SUBGOAL)
            est.frame[method] = (time.perf_counter() - start) / len(frames)
    return est


def _train_cell(config: MontezumaClassifierConfig, cell: Cell, epochs: int,
                data: dict[str, SubgoalDataset], folder: Path, progress: OnProgress) -> Any:
    """Train (or continue, or reopen) the cell's classifier run in `folder`; `progress` is told
    of every epoch."""
    from hypcli.classifiers.train import continue_training

    return continue_training(_classifier_config(config, cell.method, cell.seed, epochs),
                             training_data(data, list(cell.rooms), cell.method), folder,
                             keep_checkpoint=False, show_progress=False, progress=progress)


def _cell_row(cell: Cell, run: Any, data: dict[str, SubgoalDataset], epochs: int,
              steps_per_epoch: int, folder: str) -> dict[str, Any]:
    """A finished cell's record: what it trained on and how it scored."""
    pick = np.isin(data["train"].state["room"], cell.rooms)
    return {"key": cell.key, "method": cell.method, "seed": cell.seed, "n_rooms": cell.n_rooms,
            "rooms": list(cell.rooms), "added_rooms": list(cell.added), "k": run.k,
            "epochs": epochs, "steps": epochs * steps_per_epoch, "train_states": int(pick.sum()),
            "train_positives": int((data["train"].labels[SUBGOAL][pick] == 1).sum()),
            "classifier_run": folder, "train_seconds": float(run.record.get("train_seconds", 0.0)),
            "torch_threads": torch.get_num_threads(),
            **score_run(run, data["eval"], list(cell.rooms))}


def run_montezuma_classifier(config: MontezumaClassifierConfig) -> Path:
    """Run (or continue) the classifier experiment; returns the run folder.

    Finished cells are kept and skipped, so an interrupted run continues where it stopped
    and more seeds can be added later. Results and Figure 2 are rewritten at the end.
    """
    from hypcli.experiments.plots_montezuma import figure2

    config = check_config(config)
    torch.set_num_threads(config.threads)
    experiment = RunFolder.open(config.out, EXPERIMENT_FORMAT, EXPERIMENT_VERSION, WHAT,
                                settings(config), force=config.force)
    out = experiment.path
    missing = [name for name in _datasets(config) if not (out / "data" / f"{name}.h5").is_file()]
    if missing:
        states = sum(n for name, n in dataset_states(config).items() if name in missing)
        console.print(f"collecting {', '.join(missing)} data: at most {states} states, "
                      f"about {format_seconds(states / COLLECT_RATE)}")
    cells = grid(config)
    pending = [c for c in cells if experiment.cell(c.key, cell_identity(c)) is None]
    data = collect_data(config, load_observations=bool(pending))
    scale = config.resolved_scale()
    batch = _classifier_config(config, "cnn", 0, 1).batch_size
    room = data["train"].state["room"]
    if pending:
        est = calibrate(config, data)
        plan = {}
        for c in pending:
            states = int(np.isin(room, c.rooms).sum())
            plan[c.key] = (-(-states // batch), scale.cell_epochs(states, batch))
        seconds = sum(est.cell_seconds(c.method, plan[c.key][1], plan[c.key][0], len(data["eval"]))
                      for c in pending)
        console.print(f"{len(pending)} of {len(cells)} cells to train ({len(cells) - len(pending)} "
                      f"done): estimated {format_seconds(seconds)} at {config.threads} torch "
                      f"thread(s)")
        with progress_bar(config.show_progress) as progress:
            overall = progress.add_task("montezuma classifiers", total=len(pending))
            epoch_task = progress.add_task("epochs", total=1)
            for cell in pending:
                steps, epochs = plan[cell.key]
                progress.update(overall, info=f"{cell.method} seed {cell.seed}, "
                                              f"{cell.n_rooms} room(s)")
                progress.reset(epoch_task, total=epochs)
                folder = out / "classifiers" / cell.key
                start = time.perf_counter()
                run = _train_cell(config, cell, epochs, data, folder,
                                  bar_progress(progress, epoch_task))
                row = _cell_row(cell, run, data, epochs, steps, str(folder.relative_to(out)))
                row["cell_seconds"] = round(time.perf_counter() - start, 3)
                experiment.save_cell(cell.key, row)
                progress.update(overall, advance=1)
    rows = [experiment.cell(c.key, cell_identity(c)) for c in cells]
    write_results(config, [r for r in rows if r is not None])
    figure2(out / "results.json", out / "figure2.png")
    experiment.complete()
    return out


def read_experiment(folder: Path) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The record and the finished cells of a `hyp montezuma-classifier` run folder (what
    `hyp montezuma-policy` builds on); a single classifier run is refused by name."""
    experiment = RunFolder(folder, EXPERIMENT_FORMAT, EXPERIMENT_VERSION, WHAT)
    try:
        record = experiment.read()
    except HypError:
        from hypcli.classifiers.run import read_run_record

        try:
            run = read_run_record(Path(folder))
        except HypError:
            raise HypError(f"{folder}: not a {WHAT} (no readable run.json of one)") from None
        raise HypError(f"{folder} is a single {run.get('domain')} classifier run; --classifiers takes "
                       f"the folder of `hyp montezuma-classifier`") from None
    cells = experiment.cells()
    if not cells:
        raise HypError(f"{folder}: the classifier experiment has no finished cells")
    return record, cells


def cell_identity(cell: Cell) -> dict[str, Any]:
    """What a stored cell must match to count as this cell's result."""
    return {"rooms": list(cell.rooms)}


# -- results --------------------------------------------------------------------------------

CSV_COLUMNS = ("method", "seed", "n_rooms", "added_rooms", "rooms", "k", "epochs", "steps",
               "train_states", "train_positives", "best_member", "best_balanced_accuracy", "best_member_accuracy",
               "best_accuracy", "best_accuracy_member", "mean_member_balanced_accuracy",
               "unseen_best_balanced_accuracy", "unseen_max_balanced_accuracy", "eval_states",
               "eval_positives", "eval_unseen_states", "train_seconds", "torch_threads",
               "classifier_run")
SUMMARY_METRICS = ("best_balanced_accuracy", "best_accuracy", "unseen_best_balanced_accuracy")


def summarize(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Mean and (population) std over seeds per method and room count."""
    summary = []
    for method in EXPERIMENT_METHODS:
        for n in sorted({r["n_rooms"] for r in rows if r["method"] == method}):
            group = [r for r in rows if r["method"] == method and r["n_rooms"] == n]
            entry: dict[str, Any] = {"method": method, "n_rooms": n, "seeds": len(group),
                                     "added_rooms": group[0]["added_rooms"]}
            for metric in SUMMARY_METRICS:
                values = np.array([r[metric] for r in group], dtype=float)
                entry[f"{metric}_mean"] = float(np.mean(values))
                entry[f"{metric}_std"] = float(np.std(values))
            summary.append(entry)
    return summary


def write_results(config: MontezumaClassifierConfig, rows: list[dict[str, Any]]) -> None:
    """results.csv (one row per cell) and results.json (cells, summary, settings, provenance)."""
    out = Path(config.out)
    write_csv(out / "results.csv", CSV_COLUMNS,
              [{**row, **{k: " ".join(map(str, row[k])) for k in ("rooms", "added_rooms")}}
               for row in rows])
    eval_file = open_dataset(out / "data" / "eval.h5", load_observations=False)
    negatives = float((eval_file.labels[SUBGOAL] == 0).mean())
    write_json(out / "results.json", {
        "format": EXPERIMENT_FORMAT, "version": EXPERIMENT_VERSION,
        "seeds": list(config.seeds), "methods": list(config.methods),
        "settings": settings(config), "majority_accuracy": negatives,
        "cells": rows, "summary": summarize(rows), "provenance": provenance()})
