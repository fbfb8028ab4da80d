"""Planning a spec: its cells in dependency order, each with a resolved config, its inputs
(refs), a CPU-seconds estimate and a digest that says whether a finished cell is still current."""

from __future__ import annotations

import hashlib
import itertools
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hypcli.errors import HypError
from hypcli.experiments.stages.table import STAGE_TYPES, Inputs
from hypcli.experiments.sweep.spec import NAME, Spec, Stage, as_mapping
from hypcli.experiments.sweep.templates import render
from hypcli.provenance import jsonable


@dataclass
class Cell:
    """One run of a stage: its values on the stage's axes, its folder, config and inputs."""

    stage: Stage
    values: dict[str, Any]
    key: str
    folder: Path
    index: int
    config: dict[str, Any] = field(default_factory=dict)
    deps: list[int] = field(default_factory=list)
    output: str = ""
    digest: str = ""
    estimate: float = 0.0

    @property
    def id(self) -> str:
        return f"{self.stage.name}/{self.key}" if self.key else self.stage.name

    @property
    def type(self) -> Any:
        return STAGE_TYPES[self.stage.type]


def _cell_key(stage: Stage, values: dict[str, Any]) -> str:
    if not values:
        return ""
    key = render(stage.key, values, f"stage {stage.name}: key") if stage.key else \
        "_".join(f"{a}-{v}" for a, v in values.items())
    key = str(key)
    if not NAME.fullmatch(key):
        raise HypError(f"stage {stage.name}: cell key {key!r} is not a usable folder name")
    return key


def _output_path(stage_type: str, folder: Path) -> Path:
    names = {"collect-minigrid": "data.h5", "collect-montezuma": "data.h5",
             "eval-classifiers": "eval.json", "report": "report.md"}
    return folder / names[stage_type] if stage_type in names else folder


def _resolve_refs(value: Any, cell: Cell, cells: list[Cell], where: str) -> Any:
    if isinstance(value, list):
        return [_resolve_refs(v, cell, cells, where) for v in value]
    if not isinstance(value, dict):
        return value
    if "ref" not in value:
        return {k: _resolve_refs(v, cell, cells, where) for k, v in value.items()}
    bad = sorted(set(value) - {"ref", "where", "many", "optional", "as"})
    if bad:
        raise HypError(f"{where}: a ref takes ref, where, many, optional and as, not '{bad[0]}'")
    target = value["ref"]
    pool = [c for c in cells if c.stage.name == target]
    if not pool:
        raise HypError(f"{where}: ref '{target}' is not an earlier stage")
    if value.get("as") == "folder":
        cell.deps.extend(c.index for c in pool)
        return str(pool[0].folder.parent if pool[0].key else pool[0].folder)
    if value.get("as") not in (None, "output"):
        raise HypError(f"{where}: ref 'as' is output or folder, not {value['as']!r}")
    wanted = {a: v for a, v in cell.values.items() if a in pool[0].stage.axes}
    wanted.update(as_mapping(value.get("where"), f"{where}: where"))
    unknown = sorted(set(wanted) - set(pool[0].stage.axes))
    if unknown:
        raise HypError(f"{where}: stage {target} has no axis '{unknown[0]}'")
    found = [c for c in pool if all(c.values[a] == v for a, v in wanted.items())]
    cell.deps.extend(c.index for c in found)
    if value.get("many"):
        return [c.output for c in found]
    if not found:
        if value.get("optional"):
            return None
        raise HypError(f"{where}: no cell of stage {target} has "
                       f"{', '.join(f'{a}={v}' for a, v in wanted.items()) or 'these values'}")
    if len(found) > 1:
        raise HypError(f"{where}: {len(found)} cells of stage {target} match; add 'where' or "
                       f"'many: true'")
    return found[0].output


def digest(record: Any) -> str:
    return hashlib.sha256(json.dumps(record, sort_keys=True, default=str).encode()).hexdigest()[:16]


def plan(spec: Spec) -> list[Cell]:
    """Every cell of the spec, in dependency order, with resolved configs and estimates."""
    cells: list[Cell] = []
    for stage in spec.stages:
        stage_cells = []
        combos = itertools.product(*stage.axes.values()) if stage.axes else [()]
        for combo in combos:
            values = dict(zip(stage.axes, combo))
            key = _cell_key(stage, values)
            folder = spec.runs / stage.name / key if key else spec.runs / stage.name
            cell = Cell(stage, values, key, folder, len(cells) + len(stage_cells))
            where = f"{spec.source}: {cell.id}"
            params = render(stage.params, {**spec.vars, **values}, where)
            params = _resolve_refs(params, cell, cells, where)
            cell.deps.extend(c.index for c in cells if c.stage.name in stage.after)
            cell.deps = sorted(set(cell.deps))
            if cell.type.name == "report" and "runs" not in params:
                params["runs"] = str(spec.runs)
            built = cell.type.build(params, folder)
            cell.config = jsonable(built)
            cell.output = str(_output_path(stage.type, folder))
            inputs: Inputs = {cells[d].output: (cells[d].stage.type, cells[d].config)
                              for d in cell.deps}
            cell.estimate = float(cell.type.estimate(cell.config, inputs))
            cell.digest = digest({"type": stage.type, "config": jsonable(built, drop_neutral=True),
                                  "inputs": [cells[d].digest for d in cell.deps]})
            stage_cells.append(cell)
        if len({c.key for c in stage_cells}) != len(stage_cells):
            raise HypError(f"{spec.source}: stage {stage.name}: two cells get the same key; "
                           f"use every axis in 'key'")
        cells.extend(stage_cells)
    return cells


LEFT_OUT = "left out"
"""The status of an unfinished cell that `--stage` did not ask for (a finished one is skipped)."""


def needed(cells: list[Cell], stages: list[str]) -> set[int]:
    """The indices of the cells of `stages` and of every cell they read from, directly or not:
    what `hyp sweep --stage` runs."""
    known = list(dict.fromkeys(c.stage.name for c in cells))
    for name in stages:
        if name not in known:
            raise HypError(f"--stage {name}: the spec has no such stage (its stages: {', '.join(known)})")
    wanted: set[int] = set()
    todo = [c.index for c in cells if c.stage.name in stages]
    while todo:
        index = todo.pop()
        if index not in wanted:
            wanted.add(index)
            todo.extend(cells[index].deps)
    return wanted
