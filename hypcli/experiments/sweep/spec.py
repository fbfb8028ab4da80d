"""Sweep specs: the packaged ones, and parsing a spec's YAML into stages, checked for structure
with one-line errors that name where the problem is."""

from __future__ import annotations

import re
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from hypcli.errors import HypError
from hypcli.experiments.stages.table import STAGE_TYPES

SPEC_KEYS = {"name", "description", "runs", "vars", "axes", "stages"}
STAGE_KEYS = {"name", "type", "over", "axes", "key", "params", "after"}
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
MARKERS = ".sweep"


def spec_names() -> list[str]:
    """The packaged specs (hypcli/specs/*.yaml), by name."""
    folder = resources.files("hypcli") / "specs"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".yaml"))


def spec_text(name: str) -> tuple[str, str]:
    """(text, where) of a packaged spec name or a spec file."""
    path = Path(name)
    if path.is_file():
        return path.read_text(), str(path)
    if name.endswith((".yaml", ".yml")) or "/" in name:
        raise HypError(f"{name}: no such spec file")
    resource = resources.files("hypcli") / "specs" / f"{name}.yaml"
    if not resource.is_file():
        raise HypError(f"unknown spec '{name}' (packaged: {', '.join(spec_names())}; or give a "
                       f"path to a .yaml file)")
    return resource.read_text(), f"hypcli/specs/{name}.yaml"


@dataclass
class Stage:
    name: str
    type: str
    axes: dict[str, list[Any]]
    key: str | None
    params: dict[str, Any]
    after: list[str]


@dataclass
class Spec:
    """A parsed spec: its stages in order, variables, runs folder, and the text it came from."""

    name: str
    description: str
    runs: Path
    vars: dict[str, Any]
    stages: list[Stage]
    text: str
    source: str


def as_mapping(value: Any, where: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise HypError(f"{where}: expected a mapping, not {type(value).__name__}")
    return value


def parse_spec(text: str, source: str, runs: Path | None = None,
               overrides: dict[str, Any] | None = None) -> Spec:
    """Check a spec's structure; every problem is a one-line HypError naming where it is."""
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise HypError(f"{source}: not valid YAML ({str(exc).splitlines()[0]})") from None
    raw = as_mapping(raw, source)
    unknown = sorted(set(raw) - SPEC_KEYS)
    if unknown:
        raise HypError(f"{source}: unknown key '{unknown[0]}' (known: {', '.join(sorted(SPEC_KEYS))})")
    name = str(raw.get("name") or Path(source).stem)
    if runs is None:
        if not raw.get("runs"):
            raise HypError(f"{source}: 'runs' (the runs folder) is required")
        runs = Path(str(raw["runs"]))
    variables = dict(as_mapping(raw.get("vars"), f"{source}: vars"))
    for key, value in (overrides or {}).items():
        if key not in variables:
            raise HypError(f"--set {key}: the spec has no variable '{key}' (it has: "
                           f"{', '.join(sorted(variables)) or 'none'})")
        variables[key] = value
    axes = as_mapping(raw.get("axes"), f"{source}: axes")
    for axis, values in axes.items():
        if not isinstance(values, list) or not values:
            raise HypError(f"{source}: axis '{axis}' needs a non-empty list of values")
    if not isinstance(raw.get("stages"), list) or not raw["stages"]:
        raise HypError(f"{source}: 'stages' must be a non-empty list")
    stages: list[Stage] = []
    for i, entry in enumerate(raw["stages"]):
        where = f"{source}: stage {i + 1}"
        entry = as_mapping(entry, where)
        bad = sorted(set(entry) - STAGE_KEYS)
        if bad:
            raise HypError(f"{where}: unknown key '{bad[0]}' (known: {', '.join(sorted(STAGE_KEYS))})")
        sname = str(entry.get("name", ""))
        if not NAME.fullmatch(sname) or sname == MARKERS:
            raise HypError(f"{where}: 'name' must be letters, digits, '_', '-' or '.', not {sname!r}")
        where = f"{source}: stage {sname}"
        if any(s.name == sname for s in stages):
            raise HypError(f"{where}: two stages have this name")
        stype = entry.get("type")
        if stype not in STAGE_TYPES:
            raise HypError(f"{where}: unknown stage type {stype!r} (known: {', '.join(STAGE_TYPES)})")
        local = as_mapping(entry.get("axes"), f"{where}: axes")
        over = entry.get("over") or []
        if not isinstance(over, list):
            raise HypError(f"{where}: 'over' must be a list of axis names")
        stage_axes: dict[str, list[Any]] = {}
        for axis in over:
            values = local.get(axis, axes.get(axis))
            if values is None:
                raise HypError(f"{where}: unknown axis '{axis}' (spec axes: "
                               f"{', '.join(sorted(axes)) or 'none'})")
            if not isinstance(values, list) or not values:
                raise HypError(f"{where}: axis '{axis}' needs a non-empty list of values")
            stage_axes[str(axis)] = values
        extra = sorted(set(local) - set(over))
        if extra:
            raise HypError(f"{where}: axis '{extra[0]}' is given values but is not in 'over'")
        after = entry.get("after") or []
        if not isinstance(after, list) or any(a not in {s.name for s in stages} for a in after):
            raise HypError(f"{where}: 'after' must list earlier stages")
        if STAGE_TYPES[stype].name == "report" and not after:
            after = [s.name for s in stages]
        key = entry.get("key")
        if key is not None and not over:
            raise HypError(f"{where}: 'key' names the cells of a stage with 'over'")
        stages.append(Stage(sname, stype, stage_axes, None if key is None else str(key),
                            dict(as_mapping(entry.get("params"), f"{where}: params")), list(after)))
    return Spec(name, str(raw.get("description", "")), Path(runs).resolve(), variables, stages,
                text, source)


def load_spec(name: str, runs: Path | None = None, overrides: dict[str, Any] | None = None) -> Spec:
    text, source = spec_text(name)
    return parse_spec(text, source, runs, overrides)
