"""The stage types a sweep can run: each builds an existing stage's config and calls its function.

A stage type turns a cell's resolved parameters into the stage's config (a plain JSON record,
compared on resume), runs the stage function into the cell's folder, and estimates the cell's
CPU-seconds for `hyp sweep --dry-run` from the measured rates in `RATES`.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hypcli.errors import HypError
from hypcli.provenance import jsonable
from hypcli.settings import type_hints

Inputs = dict[str, tuple[str, dict[str, Any]]]

RATES = {
    "minigrid_collect_states_per_s": 16_547,
    "classifier_member_samples_per_s_nature": 1_350,
    "classifier_member_samples_per_s_small": 3_300,
    "classifier_member_samples_per_s_minigrid": 850,
    "classifier_member_samples_per_s_cells-max": 6_300,
    "classifier_unlabeled_factor": 1.45,
    "classifier_unlabeled_factor_minigrid": 2.76,
    "classifier_unlabeled_factor_cells-max": 2.04,
    "classifier_member_samples_per_s_minigrid_patches": 4_040,  # minigrid with patch_lookup
    "classifier_unlabeled_factor_minigrid_patches": 1.46,
    "agent_env_steps_per_s": 180,  # 100k-step perfect and planted runs, two at a time on 2 cores
    "agent_env_steps_per_s_tiles": 250,  # the same with dqn torso tiles (doormultikey-redundancy)
    "agent_env_steps_per_s_no_updates": 4_800,  # the explorer alone: a flat DQN that never updates
    "montezuma_collect_states_per_s": 1_455,
    "montezuma_option_steps_per_s": 228,
}
"""Measured rates behind the dry-run estimates, on a 2-core x86_64 machine at 1 torch thread.

Collection: `hyp collect` end to end (docs/benchmarks.md). Classifiers, one rate per network
(`hypcli.classifiers.model.ARCHS`, each at the batch size of the preset that uses it): member-
samples (samples x members x subgoals) per second of training on all 5 DoorMultiKey subgoals of
the 964 states of task 0. nature and small: per second of the training loop; divdis and dbat
take 1.45x as long per member for their unlabeled batches. minigrid (the `minigrid` preset,
batches of 32) and cells-max (`minigrid-cells`, 64): process CPU seconds per epoch of `hyp
train-classifiers`, the difference of a short and a longer run so that start-up is left out, cnn
for the rate and 3-member divdis for that network's unlabeled factor (docs/benchmarks.md);
minigrid_patches, the same with `patch_lookup` on. Agent: the process CPU-seconds (each cell's
done marker) of the 18 100k-step cells doormultikey-planted-k ran (perfect, planted K=2, 3 and
5: 173-204 steps/s, median 182, two at a time beside other work; earlier perfect and planted K=3
cells measured 152-170 and, on a quieter machine, about 240), and of doormultikey-planted's
explorer-alone cells (a flat DQN whose replay never reaches its start size, so it never updates:
4,700-4,900 steps/s). Agents on the tile-id torso (`dqn.torso = "tiles"`): set at 180 x the
1.39x of a 20k-step perfect run measured both ways side by side (docs/benchmarks.md), then
measured by the 26 cells of doormultikey-redundancy that ran from start to end (perfect with 1
and with 3 policies, defaults, two at a time beside other work): 212-299 steps/s, median 244
(1 policy 232, 3 policies 258). The flat DQN on tiles is priced at the same rate: `hyp run-agent
--method flat-dqn --task-seed 4 --steps 20000` took 48.9 CPU-s on tiles against 71.2 on frames
(1.46x), both at once beside a sweep. Montezuma: collection and the option DQN on frame replay
(docs/benchmarks.md)."""

SAME_COST = {"minigrid-max": "minigrid"}
"""Networks priced at another's rate: minigrid-max has the authors' convolutions and layers,
only its head pools over positions before them."""


def _priced_as(arch: str, patch_lookup: bool = False) -> str:
    """The network whose measured rates price `arch`; `_patches` where the lookup trains it."""
    return SAME_COST.get(arch, arch) + ("_patches" if patch_lookup else "")


def classifier_rate(arch: str, patch_lookup: bool = False) -> float:
    """Member-samples per CPU-second of training network `arch` (labeled batches only)."""
    prefix = "classifier_member_samples_per_s_"
    key = prefix + _priced_as(arch, patch_lookup)
    if key not in RATES:
        measured = ", ".join(k[len(prefix):] for k in RATES if k.startswith(prefix))
        raise HypError(f"no measured training rate for classifier network '{arch}' "
                       f"(measured: {measured})")
    return RATES[key]


def unlabeled_factor(arch: str, patch_lookup: bool = False) -> float:
    """How much longer a divdis or dbat member trains than a cnn on network `arch`, for its
    unlabeled batches: the network's own measured factor, else the one of nature and small."""
    return RATES.get(f"classifier_unlabeled_factor_{_priced_as(arch, patch_lookup)}",
                     RATES["classifier_unlabeled_factor"])


@dataclass(frozen=True)
class StageType:
    """How a sweep runs one kind of stage.

    `build(params, folder)` -> the stage's config, a dataclass or a JSON record (the sweep keeps
    it as JSON); `run(config, folder)` -> the output path;
    `estimate(config, inputs)` -> CPU-seconds, where `inputs` maps the output path of each
    upstream cell to its (stage type, config), for inputs that do not exist yet. `resumable`: a cell killed midway continues in its
    folder (the stage resumes itself) instead of starting over. `aggregate`: the stage reads
    whatever its inputs produced, so it runs after them even when some failed, and every time.
    """

    name: str
    help: str
    build: Callable[[dict[str, Any], Path], Any]
    run: Callable[[dict[str, Any], Path], Path]
    estimate: Callable[[dict[str, Any], Inputs], float]
    resumable: bool = False
    aggregate: bool = False


# -- building dataclass configs from spec parameters ----------------------------------------------

def _accepts(hint: Any, cls: type) -> bool:
    if hint is cls:
        return True
    return typing.get_origin(hint) in (typing.Union, types.UnionType) and cls in typing.get_args(hint)


def _tuple_hint(hint: Any) -> bool:
    return typing.get_origin(hint) is tuple or any(typing.get_origin(a) is tuple
                                                   for a in typing.get_args(hint))


def make_config(cls: type, params: dict[str, Any], where: str, **fixed: Any) -> Any:
    """`cls(**params, **fixed)` with paths, tuples and nested dataclasses converted.

    An unknown key, a key the sweep sets itself (`fixed`) or a value of the wrong kind is a
    one-line HypError naming `where`.
    """
    hints = type_hints(cls)
    names = {f.name for f in dataclasses.fields(cls)}
    values: dict[str, Any] = {}
    for key, value in params.items():
        if key in fixed:
            raise HypError(f"{where}: '{key}' is set by the sweep, drop it from the spec")
        if key not in names:
            raise HypError(f"{where}: unknown parameter '{key}' (known: {', '.join(sorted(names - set(fixed)))})")
        hint = hints[key]
        if dataclasses.is_dataclass(hint) and isinstance(hint, type):
            if not isinstance(value, dict):
                raise HypError(f"{where}: '{key}' takes a mapping of {hint.__name__} settings")
            value = make_config(hint, value, f"{where}.{key}")
        elif value is None:
            pass
        elif _accepts(hint, Path):
            value = Path(value)
        elif _tuple_hint(hint):
            value = tuple(value) if isinstance(value, (list, tuple)) else (value,)
        elif _accepts(hint, bool) or hint is bool:
            if not isinstance(value, bool):
                raise HypError(f"{where}: '{key}' must be true or false, not {value!r}")
        elif _accepts(hint, int) and not _accepts(hint, float):
            if not isinstance(value, int) or isinstance(value, bool):
                raise HypError(f"{where}: '{key}' must be an integer, not {value!r}")
        elif _accepts(hint, float):
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise HypError(f"{where}: '{key}' must be a number, not {value!r}")
            value = float(value)
        values[key] = value
    return cls(**values, **fixed)


def _rebuild(cls: type, record: dict[str, Any]) -> Any:
    """The dataclass a JSON config record came from (the inverse of `jsonable`)."""
    return make_config(cls, {k: v for k, v in record.items()}, cls.__name__)


# -- DoorMultiKey -----------------------------------------------------------------------------------

def _minigrid_states(seeds: list[int], size: int, random_placements: int) -> int:
    from hypcli.data.collect_minigrid import systematic_states
    from hypcli.envs.layout import make_layout

    return sum(len(systematic_states(make_layout(s, size))) + random_placements for s in seeds)


def _build_collect_minigrid(params: dict[str, Any], folder: Path) -> Any:
    from hypcli.data.collect_minigrid import MiniGridCollectConfig

    config = make_config(MiniGridCollectConfig, params, "collect-minigrid",
                         out=folder / "data.h5", force=True)
    config.seeds = list(config.seeds)
    return config


def _run_collect_minigrid(config: dict[str, Any], folder: Path) -> Path:
    from hypcli.data.collect_minigrid import MiniGridCollectConfig, collect_minigrid

    return Path(collect_minigrid(_rebuild(MiniGridCollectConfig, config), show_progress=False))


def _estimate_collect_minigrid(config: dict[str, Any], inputs: Inputs) -> float:
    states = _minigrid_states(config["seeds"], config["size"], config["random_placements"])
    return states / RATES["minigrid_collect_states_per_s"]


CLASSIFIER_INPUTS = ("labeled", "unlabeled", "subgoal")


def _build_train_classifiers(params: dict[str, Any], folder: Path) -> dict[str, Any]:
    from hypcli.classifiers.config import PRESET_KEYS, load_preset, resolve_config
    from hypcli.classifiers.train import parse_subgoals

    params = dict(params)
    labeled = params.pop("labeled", None)
    unlabeled = params.pop("unlabeled", None) or []
    subgoal = params.pop("subgoal", "all")
    preset = params.pop("preset", None)
    domain = params.pop("domain", None)
    if not labeled:
        raise HypError("train-classifiers: 'labeled' (a dataset or a list of them) is required")
    if preset is None and domain is None:
        raise HypError("train-classifiers: give a 'preset' (e.g. minigrid-demo) or a 'domain'")
    domain = domain or load_preset(preset).domain
    allowed = {"method", "seed", "threads", *PRESET_KEYS} - {"domain"}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise HypError(f"train-classifiers: unknown parameter '{unknown[0]}' (known: "
                       f"{', '.join(sorted(allowed | {'labeled', 'unlabeled', 'subgoal', 'preset', 'domain'}))})")
    params.setdefault("threads", 1)
    config = resolve_config(domain, preset, **params)
    config.subgoals = parse_subgoals(subgoal, domain)
    as_list = (lambda v: [str(p) for p in (v if isinstance(v, list) else [v])])
    return {"classifier": config.to_dict(), "labeled": as_list(labeled),
            "unlabeled": as_list(unlabeled) if config.uses_unlabeled else []}


def _run_train_classifiers(config: dict[str, Any], folder: Path) -> Path:
    from hypcli.classifiers.config import ClassifierConfig
    from hypcli.classifiers.train import continue_training, load_training_data

    cfg = ClassifierConfig.from_dict(config["classifier"]).validate()
    _, data = load_training_data([Path(p) for p in config["labeled"]],
                                 [Path(p) for p in config["unlabeled"]], ",".join(cfg.subgoals),
                                 cfg.method)
    return Path(continue_training(cfg, data, folder, show_progress=False).path)


def _dataset_states(path: str, inputs: Inputs) -> int:
    """States in a dataset: read from the file, or counted from the cell that will write it."""
    from hypcli.data.schema import open_dataset

    if path in inputs and inputs[path][0] == "collect-minigrid":
        c = inputs[path][1]
        return _minigrid_states(c["seeds"], c["size"], c["random_placements"])
    if Path(path).is_file():
        return len(open_dataset(Path(path), load_observations=False))
    raise HypError(f"train-classifiers: {path} does not exist and no stage of the sweep writes it")


def _estimate_train_classifiers(config: dict[str, Any], inputs: Inputs) -> float:
    cls = config["classifier"]
    states = sum(_dataset_states(p, inputs) for p in config["labeled"])
    members = (1 if cls["method"] == "cnn" else cls["members"]) * len(cls["subgoals"])
    lookup = bool(cls.get("patch_lookup", False))
    factor = unlabeled_factor(cls["arch"], lookup) if cls["method"] in ("divdis", "dbat") else 1.0
    return cls["epochs"] * states * members * factor / classifier_rate(cls["arch"], lookup)


def _build_train_options(params: dict[str, Any], folder: Path) -> Any:
    from hypcli.options.config import TrainOptionsConfig

    return make_config(TrainOptionsConfig, params, "train-options", out=folder, force=True)


def _run_train_options(config: dict[str, Any], folder: Path) -> Path:
    from hypcli.options.train import TrainOptionsConfig, run_train_options

    return Path(run_train_options(_rebuild(TrainOptionsConfig, config), show_progress=False))


def _option_count(classifiers: str | None, inputs: Inputs) -> int:
    """Options a run gets: 5 ground-truth ones, or one per member of its classifier run."""
    import yaml

    if classifiers is None:
        return 5
    if classifiers in inputs:
        record = inputs[classifiers][1]["classifier"]
    else:
        try:
            record = yaml.safe_load((Path(classifiers) / "config.yaml").read_text())
        except (OSError, yaml.YAMLError):
            raise HypError(f"{classifiers}: not a classifier run, and no stage of the sweep "
                           f"writes it") from None
    return (1 if record["method"] == "cnn" else int(record["members"])) * len(record["subgoals"])


def _estimate_train_options(config: dict[str, Any], inputs: Inputs) -> float:
    n = _option_count(config["classifiers"], inputs)
    return (config["steps"] * n + config["eval_episodes"] * n * config["timeout"]) \
        / RATES["agent_env_steps_per_s"]


def _build_run_agent(params: dict[str, Any], folder: Path) -> Any:
    from hypcli.agent import AgentConfig

    if "options" in params:
        params = dict(params)
        params["options_dir"] = params.pop("options")
    config = make_config(AgentConfig, params, "run-agent", out=folder, force=True)
    if config.options_dir is not None and (Path(config.options_dir) / "options").is_dir():
        config.options_dir = Path(config.options_dir) / "options"
    return config


def _run_run_agent(config: dict[str, Any], folder: Path) -> Path:
    """Train the cell's agent in its own folder, in place, so that its checkpoints survive a
    kill; a folder left by a killed cell continues from its last checkpoint."""
    from hypcli.agent import AgentConfig, run_agent
    from hypcli.agent.hierarchical import CHECKPOINT
    from hypcli.runfolder import is_complete

    cfg = _rebuild(AgentConfig, config)
    if is_complete(folder):
        return folder
    killed = (folder / "checkpoint" / CHECKPOINT).is_file()
    if not killed and folder.is_dir():
        shutil.rmtree(folder)  # a start that left no checkpoint: begin again
    return Path(run_agent(dataclasses.replace(cfg, force=False, resume=killed), show_progress=False))


def _estimate_run_agent(config: dict[str, Any], inputs: Inputs) -> float:
    if config["method"] == "flat-dqn" and config["dqn"]["replay_start_size"] >= config["steps"]:
        return config["steps"] / RATES["agent_env_steps_per_s_no_updates"]
    tiles = config["dqn"].get("torso") == "tiles"
    return config["steps"] / RATES["agent_env_steps_per_s_tiles" if tiles else "agent_env_steps_per_s"]


def _build_eval_classifiers(params: dict[str, Any], folder: Path) -> dict[str, Any]:
    allowed = {"run", "data", "best_by", "threshold"}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise HypError(f"eval-classifiers: unknown parameter '{unknown[0]}' (known: {', '.join(sorted(allowed))})")
    if "run" not in params or not params.get("data"):
        raise HypError("eval-classifiers: 'run' (a classifier run) and 'data' (datasets) are required")
    from hypcli.classifiers.config import EvalConfig

    data = params["data"] if isinstance(params["data"], list) else [params["data"]]
    settings = EvalConfig(**{k: params[k] for k in ("best_by", "threshold") if k in params})
    return {"run": str(params["run"]), "data": [str(d) for d in data],
            "best_by": settings.best_by, "threshold": float(settings.threshold)}


def _run_eval_classifiers(config: dict[str, Any], folder: Path) -> Path:
    from hypcli.classifiers import load_classifier_run
    from hypcli.classifiers.evaluate import evaluate_run, save_json

    record = evaluate_run(load_classifier_run(Path(config["run"])), [Path(d) for d in config["data"]],
                          best_by=config["best_by"], threshold=config["threshold"])
    return save_json(record, folder / "eval.json")


def _build_plot_minigrid(params: dict[str, Any], folder: Path) -> dict[str, Any]:
    allowed = {"runs", "subgoal", "method"}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise HypError(f"plot-minigrid: unknown parameter '{unknown[0]}' (known: {', '.join(sorted(allowed))})")
    if "runs" not in params:
        raise HypError("plot-minigrid: 'runs' (the agent stage, e.g. {ref: agent, as: folder}, or a "
                       "list of them) is required")
    runs = params["runs"]
    return {"runs": [str(r) for r in runs] if isinstance(runs, list) else str(runs),
            "subgoal": params.get("subgoal", "CollectRedKey"), "method": params.get("method")}


def _run_plot_minigrid(config: dict[str, Any], folder: Path) -> Path:
    from hypcli.experiments.reporting.plots import make_figures

    runs = config["runs"]
    make_figures([Path(r) for r in runs] if isinstance(runs, list) else Path(runs), folder,
                 subgoal=config["subgoal"], method=config["method"])
    return folder


# -- Montezuma ----------------------------------------------------------------------------------------

def _build_collect_montezuma(params: dict[str, Any], folder: Path) -> Any:
    from hypcli.data.collect_montezuma import resolve_rooms
    from hypcli.experiments.stages.montezuma.classifier import collect_config

    allowed = {"scale", "dataset", "rooms"}
    unknown = sorted(set(params) - allowed)
    if unknown:
        raise HypError(f"collect-montezuma: unknown parameter '{unknown[0]}' (known: {', '.join(sorted(allowed))})")
    if "dataset" not in params:
        raise HypError("collect-montezuma: 'dataset' (train, eval, unlabeled or confirm) is required")
    rooms = {"rooms": tuple(params["rooms"])} if params.get("rooms") is not None else {}
    config = collect_config(str(params.get("scale", "demo")), str(params["dataset"]),
                            folder / "data.h5", **rooms)
    resolve_rooms(config.rooms, config.unlabeled)
    return config


def _run_collect_montezuma(config: dict[str, Any], folder: Path) -> Path:
    from hypcli.data.collect_montezuma import MontezumaCollectConfig, collect_montezuma

    return Path(collect_montezuma(_rebuild(MontezumaCollectConfig, config), show_progress=False).path)


def _montezuma_states(config: dict[str, Any]) -> int:
    from hypcli.data.collect_montezuma import MontezumaCollectConfig, max_states

    collect = _rebuild(MontezumaCollectConfig, config)
    return max_states(collect.rooms, collect)


def _estimate_collect_montezuma(config: dict[str, Any], inputs: Inputs) -> float:
    return _montezuma_states(config) / RATES["montezuma_collect_states_per_s"]


def _build_montezuma_classifier(params: dict[str, Any], folder: Path) -> Any:
    """One cell's MontezumaClassifierConfig: `params` name one `method`, `seed` and `n_rooms`,
    the datasets (`train`, `eval`, `unlabeled`, kept in `data`) and other settings. Its torch
    threads are its runner's (the sweep gives each cell one; the command its --threads)."""
    from hypcli.experiments.stages.montezuma.classifier import (UNLABELED_METHODS,
                                                                MontezumaClassifierConfig,
                                                                check_config)

    params = dict(params)
    cell = {"methods": (params.pop("method", "divdis"),), "seeds": (params.pop("seed", 0),),
            "room_counts": (params.pop("n_rooms", 1),)}
    data = {name: params.pop(name, None) for name in ("train", "eval", "unlabeled")}
    if not data["train"] or not data["eval"] or (cell["methods"][0] in UNLABELED_METHODS
                                                 and not data["unlabeled"]):
        raise HypError("montezuma-classifier: 'train' and 'eval' (collect-montezuma datasets, e.g. "
                       "{ref: data, where: {dataset: train}}) are required, and 'unlabeled' for "
                       "divdis and dbat")
    return check_config(make_config(
        MontezumaClassifierConfig, params, "montezuma-classifier", out=folder, force=False,
        show_progress=False, threads=1, data={name: str(path) for name, path in data.items() if path},
        **cell))


def _run_montezuma_classifier(config: dict[str, Any], folder: Path) -> Path:
    from hypcli.experiments.stages.montezuma.classifier import MontezumaClassifierConfig, run_cell

    return run_cell(_rebuild(MontezumaClassifierConfig, config), folder)


def _estimate_montezuma_classifier(config: dict[str, Any], inputs: Inputs) -> float:
    """Training on the rooms of the cell's steps (their share of the training collection's
    states) and scoring on the evaluation set."""
    from hypcli.classifiers import resolve_config
    from hypcli.experiments.stages.montezuma.classifier import (UNLABELED_METHODS,
                                                                MontezumaClassifierConfig,
                                                                collect_config)

    cfg = _rebuild(MontezumaClassifierConfig, config)
    scale = cfg.resolved_scale()
    [method], [n_rooms] = cfg.methods, cfg.counts()
    preset = resolve_config("montezuma", arch=scale.arch, members=cfg.members)
    rate = classifier_rate(scale.arch)
    steps = cfg.room_steps()
    collected = {name: _montezuma_states(jsonable(collect_config(cfg.scale, name, Path(name), cfg.rooms)))
                 for name in ("train", "eval")}
    states = collected["train"] / sum(len(step) for step in steps) \
        * sum(len(step) for step in steps[:n_rooms])
    epochs = scale.cell_epochs(int(states), preset.batch_size)
    k = 1 if method == "cnn" else preset.members
    passes = 2 if method in UNLABELED_METHODS else 1
    return (epochs * math.ceil(states / preset.batch_size) * preset.batch_size * k * passes
            + collected["eval"] * k) / rate


def _build_montezuma_policy(params: dict[str, Any], folder: Path) -> Any:
    """One option cell's MontezumaPolicyConfig: `params` name the `classifier` cell (its
    folder), the `ladder` and other settings; torch threads are the runner's."""
    from hypcli.experiments.stages.montezuma.policy import MontezumaPolicyConfig, check_scale

    params = dict(params)
    classifier, ladder = params.pop("classifier", None), params.pop("ladder", None)
    if not classifier or not isinstance(ladder, int) or isinstance(ladder, bool):
        raise HypError("montezuma-policy: 'classifier' (a montezuma-classifier cell, e.g. "
                       "{ref: classifiers}) and 'ladder' (an index into LADDERS) are required")
    config = make_config(MontezumaPolicyConfig, params, "montezuma-policy", out=folder,
                         force=False, show_progress=False, threads=1, classifiers=Path(classifier),
                         ladders=(ladder,))
    check_scale(config)
    return config


def _run_montezuma_policy(config: dict[str, Any], folder: Path) -> Path:
    from hypcli.experiments.stages.montezuma.policy import MontezumaPolicyConfig, run_cell

    return run_cell(_rebuild(MontezumaPolicyConfig, config), folder)


def _estimate_montezuma_policy(config: dict[str, Any], inputs: Inputs) -> float:
    from hypcli.experiments.stages.montezuma.config import MontezumaPolicyConfig

    scale = _rebuild(MontezumaPolicyConfig, config).resolved_scale()
    return (scale.steps + scale.executions * scale.max_episode_steps) \
        / RATES["montezuma_option_steps_per_s"]


def _build_montezuma_diversity(params: dict[str, Any], folder: Path) -> dict[str, Any]:
    unknown = sorted(set(params) - {"runs", "confirm"})
    if unknown:
        raise HypError(f"montezuma-diversity: unknown parameter '{unknown[0]}' (known: confirm, runs)")
    runs = params.get("runs")
    if not runs or not params.get("confirm"):
        raise HypError("montezuma-diversity: 'runs' (the classifier stages, e.g. "
                       "[{ref: divdis, as: folder}, ...]) and 'confirm' (a fresh evaluation set, "
                       "{ref: data, where: {dataset: confirm}}) are required")
    return {"runs": [str(r) for r in (runs if isinstance(runs, list) else [runs])],
            "confirm": str(params["confirm"])}


def _run_montezuma_diversity(config: dict[str, Any], folder: Path) -> Path:
    from hypcli.experiments.stages.montezuma.diversity import write_study

    return write_study([Path(r) for r in config["runs"]], folder, Path(config["confirm"]))


# -- the report -------------------------------------------------------------------------------------

def _build_report(params: dict[str, Any], folder: Path) -> dict[str, Any]:
    unknown = sorted(set(params) - {"runs"})
    if unknown:
        raise HypError(f"report: unknown parameter '{unknown[0]}' (known: runs)")
    return {"runs": str(params["runs"]) if "runs" in params else None}


def _run_report(config: dict[str, Any], folder: Path) -> Path:
    from hypcli.experiments.reporting.report import write_report

    return write_report(Path(config["runs"] or folder.parent), folder)


def _seconds(value: float) -> Callable[[dict[str, Any], Inputs], float]:
    return lambda _config, _inputs: value


STAGE_TYPES: dict[str, StageType] = {s.name: s for s in (
    StageType("collect-minigrid", "hyp collect minigrid: a DoorMultiKey dataset (data.h5)",
              _build_collect_minigrid, _run_collect_minigrid, _estimate_collect_minigrid),
    StageType("train-classifiers", "hyp train-classifiers: a classifier run",
              _build_train_classifiers, _run_train_classifiers, _estimate_train_classifiers,
              resumable=True),
    StageType("train-options", "hyp train-options: DQN options in one task",
              _build_train_options, _run_train_options, _estimate_train_options),
    StageType("run-agent", "hyp run-agent: the agent (or a flat baseline) on one task",
              _build_run_agent, _run_run_agent, _estimate_run_agent, resumable=True),
    StageType("eval-classifiers", "hyp eval-classifiers: member accuracies on held-out data",
              _build_eval_classifiers, _run_eval_classifiers, _seconds(30.0)),
    StageType("plot-minigrid", "hyp plot: Figures 5 and 6 from the agent runs",
              _build_plot_minigrid, _run_plot_minigrid, _seconds(10.0), aggregate=True),
    StageType("collect-montezuma", "hyp collect montezuma: one of the classifier experiment's "
              "datasets (data.h5)", _build_collect_montezuma, _run_collect_montezuma,
              _estimate_collect_montezuma),
    StageType("montezuma-classifier", "one classifier of Figure 2: a method and seed after n room "
              "steps, scored on all ladder rooms", _build_montezuma_classifier,
              _run_montezuma_classifier, _estimate_montezuma_classifier, resumable=True),
    StageType("montezuma-policy", "one option of Figures 3 and 4: a classifier cell's best member "
              "from one ladder top", _build_montezuma_policy, _run_montezuma_policy,
              _estimate_montezuma_policy),
    StageType("montezuma-diversity", "the diversity study: best member against cnn per setting",
              _build_montezuma_diversity, _run_montezuma_diversity, _seconds(600.0), aggregate=True),
    StageType("report", "hyp report: report.md, each claim of the paper checked",
              _build_report, _run_report, _seconds(20.0), aggregate=True),
)}
