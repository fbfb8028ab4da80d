"""`hyp sweep SPEC`: an experiment as a grid of stage cells, run as Ray tasks.

A spec (YAML; packaged ones in hypcli/specs/) names a runs folder, variables, grid axes and
stages:

    name: doormultikey-demo
    runs: runs/minigrid-demo           # relative to where `hyp sweep` runs
    vars: {steps: 25000}               # names for the templates; `--set steps=50000` overrides
    axes: {seed: [0, 1], method: [perfect, cnn]}
    stages:
      - name: labeled                  # one cell (no `over`): folder RUNS/labeled
        type: collect-minigrid
        params: {seeds: [0]}
      - name: agent
        type: run-agent
        over: [method, seed]           # one cell per combination: RUNS/agent/<key>
        axes: {seed: [0]}              # this stage's own values for an axis (optional)
        key: "{method}-s{seed}"        # the cell's folder name (default: method-perfect_seed-0)
        params:
          method: "{method}"           # "{expr}" alone keeps the value's type;
          task_seed: "{3 + seed % 7}"  # expressions: + - * // % on numbers, vars and axes
          steps: "{steps}"
          classifiers: {ref: classifiers, optional: true}
      - name: report
        type: report

A parameter `{ref: STAGE}` is the output of the cell of STAGE whose axis values match this
cell's on the axes both share (`where: {axis: value}` adds or overrides matches). It makes the
cell depend on that one: `many: true` takes every match as a list, `optional: true` gives null
when none matches, `as: folder` gives STAGE's folder and depends on all its cells. `after:
[STAGE, ...]` adds dependencies without a parameter; a report depends on every earlier stage.

Each cell runs as a Ray task with one CPU and one torch thread, calling the stage function
(hypcli.experiments.stages). Dependencies are Ray object refs, so a cell starts when its inputs
exist, on any node. Markers in RUNS/.sweep/cells/ record each cell's resolved config: a cell
whose done-marker matches its config (and whose inputs are unchanged) is skipped, so a killed
sweep started again redoes only unfinished cells. A cell clears only a folder the sweep itself
started for it: one that holds anything else (a run made by hand, say) is refused, never
deleted. A failing cell is retried once by Ray, then reported with its error; cells that need
it are reported blocked, the others finish.

`run_experiment` runs a grid of cells the same way in this process, without Ray: the
Montezuma commands are such grids (hypcli.experiments.montezuma).
"""

from __future__ import annotations

import ast
import datetime as _dt
import hashlib
import itertools
import json
import operator
import os
import platform
import re
import shutil
import socket
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from hypcli.atomic import remove_stale_temps, write_json, write_text
from hypcli.errors import HypError
from hypcli.experiments.stages.table import RATES, STAGE_TYPES, Inputs
from hypcli.progress import console, format_seconds, progress_bar
from hypcli.runfolder import RunFolder, is_complete
from hypcli.provenance import jsonable, provenance

SPEC_KEYS = {"name", "description", "runs", "vars", "axes", "stages"}
STAGE_KEYS = {"name", "type", "over", "axes", "key", "params", "after"}
NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]*")
MARKERS = ".sweep"


# -- specs --------------------------------------------------------------------------------------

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


def _mapping(value: Any, where: str) -> dict[str, Any]:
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
    raw = _mapping(raw, source)
    unknown = sorted(set(raw) - SPEC_KEYS)
    if unknown:
        raise HypError(f"{source}: unknown key '{unknown[0]}' (known: {', '.join(sorted(SPEC_KEYS))})")
    name = str(raw.get("name") or Path(source).stem)
    if runs is None:
        if not raw.get("runs"):
            raise HypError(f"{source}: 'runs' (the runs folder) is required")
        runs = Path(str(raw["runs"]))
    variables = dict(_mapping(raw.get("vars"), f"{source}: vars"))
    for key, value in (overrides or {}).items():
        if key not in variables:
            raise HypError(f"--set {key}: the spec has no variable '{key}' (it has: "
                           f"{', '.join(sorted(variables)) or 'none'})")
        variables[key] = value
    axes = _mapping(raw.get("axes"), f"{source}: axes")
    for axis, values in axes.items():
        if not isinstance(values, list) or not values:
            raise HypError(f"{source}: axis '{axis}' needs a non-empty list of values")
    if not isinstance(raw.get("stages"), list) or not raw["stages"]:
        raise HypError(f"{source}: 'stages' must be a non-empty list")
    stages: list[Stage] = []
    for i, entry in enumerate(raw["stages"]):
        where = f"{source}: stage {i + 1}"
        entry = _mapping(entry, where)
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
        local = _mapping(entry.get("axes"), f"{where}: axes")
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
                            dict(_mapping(entry.get("params"), f"{where}: params")), list(after)))
    return Spec(name, str(raw.get("description", "")), Path(runs).resolve(), variables, stages,
                text, source)


def load_spec(name: str, runs: Path | None = None, overrides: dict[str, Any] | None = None) -> Spec:
    text, source = spec_text(name)
    return parse_spec(text, source, runs, overrides)


# -- templates ----------------------------------------------------------------------------------

_OPS = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul,
        ast.FloorDiv: operator.floordiv, ast.Mod: operator.mod, ast.Div: operator.truediv}


def evaluate(expr: str, names: dict[str, Any], where: str) -> Any:
    """A template expression: numbers, strings and names joined by + - * / // %."""
    try:
        tree = ast.parse(expr.strip(), mode="eval")
    except SyntaxError:
        raise HypError(f"{where}: cannot read the expression '{expr}'") from None

    def walk(node: ast.AST) -> Any:
        if isinstance(node, ast.Expression):
            return walk(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float, str)):
            return node.value
        if isinstance(node, ast.Name):
            if node.id not in names:
                raise HypError(f"{where}: unknown name '{node.id}' in '{expr}' (known: "
                               f"{', '.join(sorted(names))})")
            return names[node.id]
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            try:
                return _OPS[type(node.op)](walk(node.left), walk(node.right))
            except (TypeError, ZeroDivisionError) as exc:
                raise HypError(f"{where}: '{expr}': {exc}") from None
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub):
            return -walk(node.operand)
        raise HypError(f"{where}: '{expr}' may use only numbers, names and + - * / // %")

    return walk(tree)


_WHOLE = re.compile(r"\{([^{}]+)\}")


def render(value: Any, names: dict[str, Any], where: str) -> Any:
    """Fill the templates of a parameter value; refs are kept for `resolve`."""
    if isinstance(value, str):
        whole = _WHOLE.fullmatch(value)
        if whole:
            return evaluate(whole.group(1), names, where)
        return _WHOLE.sub(lambda m: str(evaluate(m.group(1), names, where)), value)
    if isinstance(value, list):
        return [render(v, names, where) for v in value]
    if isinstance(value, dict):
        return {k: render(v, names, where) for k, v in value.items()}
    return value


# -- cells --------------------------------------------------------------------------------------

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
    wanted.update(_mapping(value.get("where"), f"{where}: where"))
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


# -- markers: what is finished --------------------------------------------------------------------

def marker(runs: Path, cell_id: str, kind: str) -> Path:
    """RUNS/.sweep/cells/<stage>__<key>.<kind>.json: a cell's started or done record."""
    return runs / MARKERS / "cells" / f"{cell_id.replace('/', '__')}.{kind}.json"


def is_done(cell: Cell, runs: Path) -> bool:
    """A done-marker with this cell's digest, and the stage's output in place: a run folder
    whose record says "complete", or the file the stage writes."""
    if cell.type.aggregate:
        return False
    try:
        record = json.loads(marker(runs, cell.id, "done").read_text())
    except (OSError, ValueError):
        return False
    output = Path(cell.output)
    finished = is_complete(output) if output.is_dir() else output.is_file()
    return record.get("digest") == cell.digest and finished


def execute_cell(job: dict[str, Any], tracker: Any, *inputs: Any) -> dict[str, Any]:
    """Run one cell (in a Ray worker): prepare its folder, call the stage, write its markers.

    A resumable stage continues a folder left by a killed run of the same config; any other
    folder the sweep started for the cell is cleared first, and a folder it did not start (no
    started-marker: a run made by hand, say) is refused, never deleted. `inputs` are the upstream cells' results: Ray runs
    this only once they exist.
    """
    import torch

    del inputs
    if tracker is not None:
        tracker.start.remote(job["id"])
    torch.set_num_threads(job.get("threads", 1))
    if Path(job["cwd"]).is_dir():
        os.chdir(job["cwd"])
    stage = STAGE_TYPES[job["type"]]
    folder, runs = Path(job["folder"]), Path(job["runs"])
    started, done = (marker(runs, job["id"], k) for k in ("started", "done"))
    try:
        same = json.loads(started.read_text()).get("digest") == job["digest"]
    except (OSError, ValueError):
        same = False
    if folder.is_dir() and any(folder.iterdir()) and not stage.aggregate \
            and not started.is_file():
        raise HypError(f"{folder} holds something this sweep did not start; move it away or "
                       f"delete it, then run the sweep again")
    done.unlink(missing_ok=True)
    if folder.exists() and not stage.aggregate and not (stage.resumable and same):
        shutil.rmtree(folder)
    write_json(started, {"digest": job["digest"], "host": socket.gethostname(),
                         "started": _now()})
    folder.mkdir(parents=True, exist_ok=True)
    begin = time.perf_counter()
    output = stage.run(job["config"], folder)
    seconds = time.perf_counter() - begin
    result = {"id": job["id"], "digest": job["digest"], "type": job["type"],
              "output": str(output), "seconds": round(seconds, 3), "host": socket.gethostname(),
              "finished": _now()}
    write_json(done, {**result, "config": job["config"], "provenance": provenance()})
    return result


def _job(cell: Cell, runs: Path, threads: int = 1) -> dict[str, Any]:
    return {"id": cell.id, "type": cell.stage.type, "config": cell.config, "folder": str(cell.folder),
            "runs": str(runs), "digest": cell.digest, "cwd": os.getcwd(), "threads": threads}


def _now() -> str:
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


# -- running in this process: the experiment commands -------------------------------------------

def run_here(spec: Spec, threads: int = 1, show_progress: bool = True, label: str = "cells") -> list[Cell]:
    """Run the unfinished cells of `spec` in this process, one after another: the same stage
    functions, markers and resume as `hyp sweep`, without Ray. Returns the plan."""
    cells = plan(spec)
    pending = [c for c in cells if not is_done(c, spec.runs)]
    console.print(f"{len(pending)} of {len(cells)} cells to run ({len(cells) - len(pending)} done): "
                  f"estimated {format_seconds(sum(c.estimate for c in pending))}")
    with progress_bar(show_progress) as progress:
        task = progress.add_task(label, total=len(pending))
        for cell in pending:
            progress.update(task, info=cell.id)
            execute_cell(_job(cell, spec.runs, threads), None)
            progress.update(task, advance=1)
    return cells


def _relocate_markers(built: Spec, final: Spec) -> None:
    """Give the markers of `built`'s cells the digests the same cells have at `final`'s runs
    folder (their configs name their folders), so a run built beside its final place resumes
    there."""
    moved = {c.id: c.digest for c in plan(final)}
    for cell in plan(built):
        for kind in ("started", "done"):
            path = marker(built.runs, cell.id, kind)
            if path.is_file():
                write_json(path, {**json.loads(path.read_text()), "digest": moved[cell.id]})


def run_experiment(run: RunFolder, settings: dict[str, Any], stages: list[dict[str, Any]], *, force: bool,
                   finish: Callable[[Path, list[Cell]], None], may_differ: tuple[str, ...] = (),
                   threads: int = 1, show_progress: bool = True, label: str = "cells") -> Path:
    """An experiment command's folder, made of stage cells: run.json (format, status, the
    settings), the cells' folders, the sweep's markers, and what `finish(folder, cells)` writes
    from the finished cells.

    A folder with the same settings (but for `may_differ`) continues where it stopped. With
    `force` the new run is built beside the old one and replaces it only when complete, so a
    kill leaves the old run as it was.
    """
    def spec(runs: Path) -> Spec:
        return parse_spec(yaml.safe_dump({"name": run.out.name, "stages": stages}), run.what, runs)

    if force and run.out.is_dir() and any(run.out.iterdir()):
        with RunFolder.new(run.out, run.format, run.version, run.what, settings, force=True) as new:
            finish(new.path, run_here(spec(new.path.resolve()), threads, show_progress, label))
            _relocate_markers(spec(new.path.resolve()), spec(run.out.resolve()))
            new.complete()
        return run.out
    remove_stale_temps(run.out)  # what a killed --force left beside the run
    opened = RunFolder.open(run.out, run.format, run.version, run.what, settings,
                            may_differ=may_differ)
    finish(opened.path, run_here(spec(opened.path.resolve()), threads, show_progress, label))
    opened.complete()
    return opened.path


# -- running ----------------------------------------------------------------------------------------

@dataclass
class Outcome:
    """What a sweep did to each cell: status (done, skipped, failed, blocked), time, error, and
    how often it was started (2: retried)."""

    cells: list[Cell]
    status: dict[int, str]
    seconds: dict[int, float]
    errors: dict[int, str]
    attempts: dict[str, int]
    wall_seconds: float
    ray_start_seconds: float

    @property
    def failed(self) -> list[Cell]:
        return [c for c in self.cells if self.status.get(c.index) in ("failed", "blocked")]


def _error_line(exc: BaseException) -> str:
    cause = getattr(exc, "cause", None) or exc
    text = str(cause).strip().splitlines()
    first = next((line for line in text if line.strip()), "")
    return f"{type(cause).__name__}: {first}"[:300]


def machine() -> dict[str, Any]:
    """The machine the sweep was driven from."""
    return {"host": socket.gethostname(), "platform": platform.platform(),
            "processor": platform.machine(), "cpus": os.cpu_count()}


def run_sweep(spec: Spec, address: str | None = None, num_cpus: int | None = None,
              show_progress: bool = True, on_settled: Any = None) -> Outcome:
    """Run every unfinished cell of `spec` on Ray (a local instance unless `address`).

    `on_settled(cell, status)` is called as each cell ends. Ray is started here and stopped
    at the end unless it was already running in this process.
    """
    import ray

    cells = plan(spec)
    runs = spec.runs
    runs.mkdir(parents=True, exist_ok=True)
    started_here = not ray.is_initialized()
    begin = time.perf_counter()
    if started_here:
        try:
            if address:
                ray.init(address=address, log_to_driver=False, configure_logging=False)
            else:
                # "local": always a new instance; with no address Ray joins a cluster that
                # `ray start` left running on this machine
                ray.init(address="local", num_cpus=num_cpus, include_dashboard=False,
                         log_to_driver=False, configure_logging=False)
        except (ConnectionError, RuntimeError, ValueError) as exc:
            raise HypError(f"cannot start Ray{f' at {address}' if address else ''}: "
                           f"{_error_line(exc)}") from None
    ray_start = time.perf_counter() - begin
    try:
        return _drive(spec, cells, show_progress, on_settled, ray_start, begin)
    finally:
        if started_here:
            ray.shutdown()


def _tracker_class() -> Any:
    import ray

    @ray.remote(num_cpus=0)
    class Tracker:
        """Which cells have started, and how often (a retry starts a cell again)."""

        def __init__(self) -> None:
            self.started: dict[str, list[float]] = {}

        def start(self, cell_id: str) -> None:
            self.started.setdefault(cell_id, []).append(time.time())

        def poll(self) -> dict[str, list[float]]:
            return self.started

    return Tracker


def _drive(spec: Spec, cells: list[Cell], show_progress: bool, on_settled: Any,
           ray_start: float, begin: float) -> Outcome:
    import ray

    runs = spec.runs
    remote = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=True)(execute_cell)
    tracker = _tracker_class().remote()
    status: dict[int, str] = {}
    seconds: dict[int, float] = {}
    errors: dict[int, str] = {}
    refs: dict[int, Any] = {}
    waiting: list[Cell] = []
    for cell in cells:
        if is_done(cell, runs):
            status[cell.index] = "skipped"
        else:
            waiting.append(cell)
    record = _SweepRecord(spec, cells, ray_start)

    def submit(cell: Cell) -> None:
        job = _job(cell, runs)
        upstream = [refs[d] for d in cell.deps if d in refs and status.get(d) != "failed"]
        refs[cell.index] = remote.remote(job, tracker, *upstream)
        status[cell.index] = "queued"

    def settle(cell: Cell, state: str) -> None:
        status[cell.index] = state
        record.write(status, seconds, errors)
        if on_settled is not None:
            on_settled(cell, state)

    view = _LiveView(cells, status, seconds, show_progress)
    with view:
        while True:
            for cell in list(waiting):
                if cell.type.aggregate:
                    if all(status.get(d) in ("done", "skipped", "failed", "blocked")
                           for d in cell.deps):
                        waiting.remove(cell)
                        submit(cell)
                else:
                    blocked = [d for d in cell.deps if status.get(d) in ("failed", "blocked")]
                    if blocked:
                        waiting.remove(cell)
                        errors[cell.index] = f"needs {cells[blocked[0]].id}, which failed"
                        settle(cell, "blocked")
                    elif all(d not in [w.index for w in waiting] for d in cell.deps):
                        waiting.remove(cell)
                        submit(cell)
            pending = {ref: i for i, ref in refs.items() if status[i] == "queued"}
            if not pending and not waiting:
                break
            ready, _ = ray.wait(list(pending), num_returns=len(pending), timeout=0.5) \
                if pending else ([], [])
            for ref in sorted(ready, key=lambda r: pending[r]):
                cell = cells[pending[ref]]
                try:
                    result = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    bad = [d for d in cell.deps if status.get(d) in ("failed", "blocked")]
                    errors[cell.index] = (f"needs {cells[bad[0]].id}, which failed" if bad
                                          else _error_line(exc))
                    settle(cell, "blocked" if bad else "failed")
                    continue
                seconds[cell.index] = float(result["seconds"])
                settle(cell, "done")
            view.update(ray.get(tracker.poll.remote()))
    attempts = {k: len(v) for k, v in ray.get(tracker.poll.remote()).items()}
    outcome = Outcome(cells, status, seconds, errors, attempts, time.perf_counter() - begin,
                      ray_start)
    record.attempts = attempts
    record.write(status, seconds, errors, finished=True)
    return outcome


class _SweepRecord:
    """RUNS/.sweep/<spec>.json and .yaml: the spec, machine, timings and every cell's state,
    rewritten as cells end (the report reads them)."""

    def __init__(self, spec: Spec, cells: list[Cell], ray_start: float) -> None:
        import ray

        self.spec, self.cells = spec, cells
        self.path = spec.runs / MARKERS / f"{spec.name}.json"
        write_text(spec.runs / MARKERS / f"{spec.name}.yaml", spec.text)
        self.head = {"spec": spec.name, "source": spec.source, "vars": spec.vars,
                     "description": spec.description, "started": _now(), "machine": machine(),
                     "ray": {"version": ray.__version__, "start_seconds": round(ray_start, 3),
                             "cluster_cpus": ray.cluster_resources().get("CPU"),
                             "nodes": len(ray.nodes())},
                     "estimated_cpu_hours": round(sum(c.estimate for c in cells) / 3600, 3),
                     "provenance": provenance()}
        self.begin = time.perf_counter()
        self.attempts: dict[str, int] = {}

    def write(self, status: dict[int, str], seconds: dict[int, float], errors: dict[int, str],
              finished: bool = False) -> None:
        rows = [{"id": c.id, "type": c.stage.type, "status": status.get(c.index, "waiting"),
                 "seconds": seconds.get(c.index), "estimate_seconds": round(c.estimate, 1),
                 "error": errors.get(c.index), "attempts": self.attempts.get(c.id),
                 "folder": str(c.folder)} for c in self.cells]
        write_json(self.path, {**self.head, "finished": _now() if finished else None,
                               "wall_seconds": round(time.perf_counter() - self.begin, 1),
                               "cpu_seconds": round(sum(seconds.values()), 1), "cells": rows})


class _LiveView:
    """A rich live table: per stage, cells done, running, queued and failed, and the time left."""

    def __init__(self, cells: list[Cell], status: dict[int, str], seconds: dict[int, float],
                 enabled: bool) -> None:
        from hypcli.progress import console

        self.cells, self.status, self.seconds = cells, status, seconds
        self.started: dict[str, list[float]] = {}
        self.begin = time.time()
        self.live = None
        if enabled:
            from rich.live import Live

            self.live = Live(self.render(), console=console, refresh_per_second=2)

    def __enter__(self) -> _LiveView:
        if self.live is not None:
            self.live.__enter__()
        return self

    def __exit__(self, *exc: Any) -> None:
        if self.live is not None:
            self.live.update(self.render())
            self.live.__exit__(*exc)

    def update(self, started: dict[str, list[float]]) -> None:
        self.started = started
        if self.live is not None:
            self.live.update(self.render())

    def eta(self) -> float:
        """Seconds left: estimates of unfinished cells, scaled by how finished cells compared
        with their estimates, over the cells that can run at once."""
        import ray

        finished = [c for c in self.cells if c.index in self.seconds]
        ratio = (sum(self.seconds[c.index] for c in finished) /
                 max(sum(c.estimate for c in finished), 1e-9)) if finished else 1.0
        now = time.time()
        left = 0.0
        for c in self.cells:
            if self.status.get(c.index) in ("queued", None):
                ran = now - self.started[c.id][-1] if c.id in self.started else 0.0
                left += max(c.estimate * ratio - ran, 0.0)
        cpus = max(ray.cluster_resources().get("CPU", 1.0), 1.0) if ray.is_initialized() else 1.0
        return left / cpus

    def render(self) -> Any:
        from rich.table import Table

        table = Table(title="hyp sweep", title_justify="left")
        for col in ("stage", "cells", "done", "skipped", "running", "queued", "failed"):
            table.add_column(col, justify="right" if col != "stage" else "left")
        for name in dict.fromkeys(c.stage.name for c in self.cells):
            group = [c for c in self.cells if c.stage.name == name]
            st = [self.status.get(c.index) for c in group]
            running = sum(s == "queued" and c.id in self.started for s, c in zip(st, group))
            table.add_row(name, str(len(group)), str(st.count("done")), str(st.count("skipped")),
                          str(running), str(st.count("queued") - running),
                          str(st.count("failed") + st.count("blocked")))
        elapsed = time.time() - self.begin
        table.caption = f"elapsed {format_seconds(elapsed)}, about {format_seconds(self.eta())} left"
        return table


def rate_assumptions() -> list[str]:
    """The measured rates the estimates rest on, one line each."""
    return [f"{name.replace('_', ' ')}: {value:,}" for name, value in RATES.items()]
