"""One definition per setting: the CLI's help and defaults are the config dataclasses' own, and
presets load into the typed config."""

from __future__ import annotations

import dataclasses
import inspect
from dataclasses import dataclass, field
from pathlib import Path

import pytest
import typer
import typer.main
import yaml

from hypcli import cli
from hypcli.agent.hierarchical import AgentConfig, PPOConfig
from hypcli.classifiers.config import PRESET_KEYS, ClassifierConfig, load_preset, preset_names
from hypcli.data.collect_minigrid import MiniGridCollectConfig
from hypcli.data.collect_montezuma import MontezumaCollectConfig
from hypcli.errors import HypError
from hypcli.experiments.stages.montezuma.classifier import MontezumaClassifierConfig
from hypcli.experiments.stages.montezuma.policy import MontezumaPolicyConfig
from hypcli.options import DQNConfig
from hypcli.options.train import TrainOptionsConfig
from hypcli.settings import build, default, field_docs, help_text, option

from cli_in_process import hyp

CONFIGS = {
    "collect minigrid": (MiniGridCollectConfig,),
    "collect montezuma": (MontezumaCollectConfig,),
    "train-classifiers": (ClassifierConfig,),
    "train-options": (TrainOptionsConfig, DQNConfig),
    "run-agent": (AgentConfig, DQNConfig),
    "montezuma-classifier": (MontezumaClassifierConfig,),
    "montezuma-policy": (MontezumaPolicyConfig,),
}
"""The commands whose options stand for config fields, and the configs they stand for."""


@dataclass
class Example:
    """A config to test the helper on."""

    steps: int = 10
    """Env steps.

    Second paragraph: for readers of the code, not the help."""
    rate: float = 0.5
    """A rate,
    over two lines."""
    names: tuple[str, ...] = ()
    where: Path | None = None
    inner: PPOConfig = field(default_factory=PPOConfig)
    """The inner settings."""


def commands() -> dict[str, tuple[object, typer.models.CommandInfo]]:
    """Every command by its full name, with its click command and its typer definition."""
    root = typer.main.get_command(cli.app)
    found = {}
    for info in cli.app.registered_commands:
        found[info.name] = (root.commands[info.name], info)
    for info in cli.collect_app.registered_commands:
        found[f"collect {info.name}"] = (root.commands["collect"].commands[info.name], info)
    return found


def settings_of(name: str) -> list[tuple[object, object]]:
    """(click parameter, Setting) for each option of command `name` built by `option`."""
    command, info = commands()[name]
    params = {p.name: p for p in command.params}
    return [(params[n], p.default.setting) for n, p in inspect.signature(info.callback).parameters.items()
            if hasattr(p.default, "setting")]


def test_field_docs_are_the_literals_under_the_fields() -> None:
    docs = field_docs(Example)
    assert set(docs) == {"steps", "rate", "inner"}
    assert help_text(Example, "steps") == "Env steps."
    assert help_text(Example, "rate") == "A rate, over two lines."
    with pytest.raises(TypeError, match="names has no docstring"):
        option(Example, "names")


def test_option_carries_help_default_and_bounds() -> None:
    steps = option(Example, "steps", lo=1)
    assert (steps.default, steps.help, steps.min, steps.max) == (10, "Env steps.", 1, None)
    rate = option(Example, "rate", lo=0.0, hi=1.0)
    assert rate.parser("0.25") == 0.25
    for bad in ("nan", "inf", "2", "x"):
        with pytest.raises(typer.BadParameter):
            rate.parser(bad)
    later = option(Example, "steps", omitted="the preset's")
    assert later.default is None and later.help == "Env steps. (default: the preset's)"
    assert default(AgentConfig, "method") is ...  # typer's "required"


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_cli_help_and_defaults_are_the_configs(name: str) -> None:
    pairs = settings_of(name)
    assert pairs, f"{name} builds no option from its config"
    for param, setting in pairs:
        want = help_text(setting.config, setting.name)
        if setting.omitted is None:
            assert param.help == want, param.name
            value = default(setting.config, setting.name)
            if isinstance(value, (list, tuple)):
                assert param.default.split(",") == [str(v) for v in value], param.name
            elif value is ...:
                assert param.required, param.name
            else:
                assert param.default == value, param.name
        else:
            assert param.help == f"{want} (default: {setting.omitted})", param.name
            assert param.default is None, param.name


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_every_option_named_after_a_field_is_built_from_it(name: str) -> None:
    command, _ = commands()[name]
    fields = {f.name for config in CONFIGS[name] for f in dataclasses.fields(config)}
    built = {param.name for param, _ in settings_of(name)}
    for param in command.params:
        flag = param.opts[0].lstrip("-").replace("-", "_")
        if flag in fields:
            assert param.name in built, f"{name} --{flag} writes its help a second time"


def test_help_shows_the_docstring(monkeypatch, capsys) -> None:
    code, stdout, _ = hyp(monkeypatch, capsys, "train-options", "--help")
    assert code == 0
    assert " ".join(help_text(DQNConfig, "replay_start_size").split()) in " ".join(stdout.split())


def test_every_config_field_has_a_docstring() -> None:
    for config in (DQNConfig, TrainOptionsConfig, AgentConfig, PPOConfig, ClassifierConfig,
                   MiniGridCollectConfig, MontezumaCollectConfig):
        missing = {f.name for f in dataclasses.fields(config)} - set(field_docs(config))
        assert not missing, f"{config.__name__}: {sorted(missing)}"


def test_build_checks_keys_and_types() -> None:
    built = build(Example, {"steps": 3, "rate": 1, "names": ["a"], "where": "x", "inner": {"lr": 0.1}},
                  "example")
    assert built == Example(steps=3, rate=1.0, names=("a",), where=Path("x"), inner=PPOConfig(lr=0.1))
    for values, words in (({"stepz": 1}, "example: unknown keys stepz"),
                          ({"steps": "3"}, "example: steps must be an integer"),
                          ({"steps": True}, "steps must be an integer"),
                          ({"rate": "fast"}, "rate must be a number"),
                          ({"inner": {"lrr": 1}}, "example: inner: unknown keys lrr"),
                          ([1], "expected a mapping")):
        with pytest.raises(HypError, match=words):
            build(Example, values, "example")


@pytest.mark.parametrize("name", ["minigrid", "montezuma"])
def test_packaged_presets_load_typed(name: str) -> None:
    assert set(preset_names()) >= {name}
    config = load_preset(name)
    assert isinstance(config, ClassifierConfig) and config.domain == name
    assert isinstance(config.lr, float) and config.preset == name


def test_preset_with_unknown_key_is_one_line(minigrid_labeled: Path, tmp_path: Path, monkeypatch,
                                             capsys) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("domain: minigrid\nlr: 0.001\nlearning_rate: 0.1\n")
    with pytest.raises(HypError, match="unknown keys learning_rate"):
        load_preset(str(bad))
    code, stdout, stderr = hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                               "--method", "cnn", "--preset", bad, "--print-config")
    assert code != 0 and "Traceback" not in stderr
    assert len(stderr.strip().splitlines()) == 1 and "learning_rate" in stderr
    bad.write_text("domain: minigrid\nseed: 3\n")  # command-line only
    with pytest.raises(HypError, match="unknown keys seed"):
        load_preset(str(bad))


def test_print_config_loads_back_to_the_same_config(minigrid_labeled: Path, tmp_path: Path,
                                                    monkeypatch, capsys) -> None:
    from hypcli.classifiers.config import resolve_config

    args = ("train-classifiers", "--labeled", minigrid_labeled, "--method", "standard",
            "--preset", "minigrid-demo", "--members", "4", "--lr", "0.003",
            "--marginal-weight", "0.5", "--print-config")
    code, printed, stderr = hyp(monkeypatch, capsys, *args)
    assert code == 0, stderr
    saved = tmp_path / "printed.yaml"
    saved.write_text(printed)
    assert set(yaml.safe_load(printed)) == set(PRESET_KEYS)
    loaded = resolve_config("minigrid", str(saved), method="standard", seed=0)
    expected = resolve_config("minigrid", "minigrid-demo", method="standard", seed=0, members=4,
                              lr=0.003, marginal_weight=0.5)
    assert dataclasses.replace(loaded, preset="") == dataclasses.replace(expected, preset="")
    code, again, _ = hyp(monkeypatch, capsys, "train-classifiers", "--labeled", minigrid_labeled,
                         "--method", "standard", "--preset", saved, "--print-config")
    assert code == 0 and again.splitlines()[2:] == printed.splitlines()[2:]
