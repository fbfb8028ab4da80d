"""Classifier configs, free of torch: training (packaged YAML presets, user copies of them, and
command-line overrides) and evaluation (`EvalConfig`)."""

from __future__ import annotations

import copy
import functools
from dataclasses import asdict, dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

import yaml

from hypcli.classifiers.archs import ARCHS
from hypcli.errors import HypError
from hypcli.provenance import NEUTRAL
from hypcli.settings import build, given
from hypcli.validation import Count, NonNegative, Positive, Range, Seed, check, one_of

METHODS = ("cnn", "standard", "divdis", "dbat")
"""cnn: one classifier; standard: k members diverse only by initialisation; divdis: k members
with the DivDis mutual-information term; dbat: k members trained in turn with D-BAT's term."""

CLASS_WEIGHTS = ("balanced", "none")


@dataclass
class ClassifierConfig:
    """Everything that decides a classifier run; stored resolved in the run's config.yaml."""

    domain: str
    """The data's domain, minigrid or montezuma; a preset names the one it is for."""
    method: str = "divdis"
    """cnn, standard, divdis or dbat."""
    subgoals: tuple[str, ...] = ()
    """The subgoals trained: a subgoal, a comma-separated list, or 'all'."""
    seed: Seed = 0
    """Seed of init and batches."""
    arch: str = "nature"
    """The network: minigrid (the authors'), nature (Nature-DQN-like), small or cells-max.

    See `hypcli.classifiers.model.ARCHS`."""
    members: Count = 3
    """Members per subgoal (k); cnn always trains 1."""
    lr: Positive = 2e-4
    """Adam learning rate."""
    diversity_weight: NonNegative = 1e-4
    """Weight of the DivDis (or D-BAT) diversity term."""
    marginal_weight: NonNegative = 0.0
    """Weight of DivDis's marginal regulariser, KL(member's mean prediction || label
    frequencies) on unlabeled data; the paper has none."""
    l2: NonNegative = 1e-4
    """L2 regularisation (Adam weight_decay)."""
    batch_size: Count = 64
    """Labeled samples per step."""
    unlabeled_batch_size: Count = 64
    """Unlabeled samples per step (divdis, dbat)."""
    epochs: Count = 30
    """Passes over the labeled data (dbat: per member)."""
    class_weights: str = "balanced"
    """balanced (positives and negatives weigh the same) or none."""
    threads: Count | None = None
    """torch threads; None leaves torch's."""
    patch_lookup: bool = field(default=False, metadata={NEUTRAL: False})
    """Train the first two convolutions on the data's distinct patches and windows
    (`hypcli.classifiers.patches`): the same network and gradients, float rounding aside, at
    several times the samples/s (docs/benchmarks.md). Frames that repeat too little are
    refused."""
    preset: str = ""
    """Packaged preset name (minigrid, minigrid-demo, montezuma, ...) or a YAML file."""

    @property
    def k(self) -> int:
        """Members per subgoal: 1 for cnn."""
        return 1 if self.method == "cnn" else self.members

    @property
    def uses_unlabeled(self) -> bool:
        return self.method in ("divdis", "dbat")

    def to_dict(self) -> dict[str, Any]:
        record = asdict(self)
        record["subgoals"] = list(self.subgoals)
        return record

    @classmethod
    def from_dict(cls, record: Any, what: str = "config") -> ClassifierConfig:
        """A stored config (a run's config.yaml, a sweep cell's), every key a field."""
        return build(cls, record, what)

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> ClassifierConfig:
        """Check every field; raises HypError naming the first bad one."""
        one_of("method", self.method, METHODS)
        one_of("arch", self.arch, tuple(ARCHS))
        one_of("class_weights", self.class_weights, CLASS_WEIGHTS)
        check(self)
        if self.method in ("standard", "divdis", "dbat") and self.members < 2:
            raise HypError(f"method {self.method} needs at least 2 members (use cnn for one)")
        for name in ("lr", "diversity_weight", "marginal_weight", "l2"):
            setattr(self, name, float(getattr(self, name)))
        return self


COMMAND_LINE_ONLY = ("method", "subgoals", "seed", "threads", "preset")
"""The fields a preset may not set: they come from the command line (or the sweep cell)."""

PRESET_KEYS = tuple(f.name for f in fields(ClassifierConfig) if f.name not in COMMAND_LINE_ONLY)
"""What a preset file may set."""


def preset_names() -> list[str]:
    """The packaged presets (hypcli/presets/*.yaml), by name."""
    folder = resources.files("hypcli") / "presets"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def preset_text(name: str) -> str:
    """The YAML text of a packaged preset or of a preset file."""
    path = Path(name)
    if name.endswith((".yaml", ".yml")) or path.is_file():
        if not path.is_file():
            raise HypError(f"{name}: no such preset file")
        return path.read_text()
    resource = resources.files("hypcli") / "presets" / f"{name}.yaml"
    if not resource.is_file():
        raise HypError(f"unknown preset '{name}' (packaged: {', '.join(preset_names())}; "
                       f"or give a path to a .yaml file)")
    return resource.read_text()


@functools.lru_cache(maxsize=64)
def _parse_yaml(text: str) -> Any:
    """A preset's text parsed once (a sweep's plan loads the preset of every cell)."""
    return yaml.safe_load(text)


def load_preset(name: str, domain: str | None = None) -> ClassifierConfig:
    """A preset as a config (fields it does not set keep their defaults), refusing unknown
    keys, ill-typed values and, with `domain`, a preset for another domain."""
    try:
        values = copy.deepcopy(_parse_yaml(preset_text(name))) or {}
    except yaml.YAMLError as exc:
        raise HypError(f"preset {name}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(values, dict):
        raise HypError(f"preset {name}: expected a mapping of settings")
    values = {"domain": domain, **values}
    if values["domain"] is None:
        raise HypError(f"preset {name}: no domain (add domain: minigrid or domain: montezuma)")
    config = build(ClassifierConfig, values, f"preset {name}", allowed=PRESET_KEYS, preset=name)
    if domain is not None and config.domain != domain:
        raise HypError(f"preset {name} is for domain '{config.domain}' but the data is {domain}")
    return config


def resolve_config(domain: str, preset: str | None = None, **overrides: Any) -> ClassifierConfig:
    """The domain's preset (or `preset`), then every override that is not None, validated.

    A preset that names another domain than the data is an error.
    """
    config = replace(load_preset(preset or domain, domain), **given(ClassifierConfig, **overrides))
    config.subgoals = tuple(config.subgoals)
    return config.validate()


METRICS = ("accuracy", "balanced_accuracy", "precision", "recall")
DEFAULT_BEST_BY = "balanced_accuracy"


@dataclass
class EvalConfig:
    """What an evaluation of a classifier run takes (`hyp eval-classifiers`, a sweep's cell)."""

    best_by: str = DEFAULT_BEST_BY
    """Metric that picks the best member: balanced_accuracy, accuracy, precision, recall."""
    threshold: Annotated[float, Range(0.0, 1.0, open_lo=True, open_hi=True)] = 0.5
    """Probability above which a member says 'holds'."""

    def __post_init__(self) -> None:
        one_of("best_by", self.best_by, METRICS)
        check(self)
