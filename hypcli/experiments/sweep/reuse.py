"""Cells another runs folder already ran (`hyp sweep --reuse OTHER`).

A cell with no inputs whose stage config, its output path aside, equals that of a finished
cell in OTHER is copied in rather than run again: perfect and the flat baselines are the same
runs in Figure 5 and in the paper's regime, and perfect under one regime is the same run in
several selection studies. Same config and seed give the same records on one CPU, so this is
the sweep's own skip of a finished cell, across folders. The copy keeps its record (commit,
CPU, the folder it ran in), and the cell's done marker names where it came from. Cells with
inputs are never reused: their configs name upstream paths, which differ between folders.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path
from typing import Any

from hypcli.atomic import write_json
from hypcli.errors import HypError
from hypcli.experiments.sweep.execute import marker
from hypcli.experiments.sweep.plan import Cell
from hypcli.experiments.sweep.spec import MARKERS
from hypcli.runfolder import is_complete


def _location_free(config: dict[str, Any]) -> dict[str, Any]:
    """A stage config without the path it writes to."""
    return {k: v for k, v in config.items() if k != "out"}


def finished_cells(folders: list[Path], runs: Path) -> list[dict[str, Any]]:
    """The done markers of the runs folders `folders` (other than `runs`) whose outputs are
    in place, oldest folder first as given."""
    found = []
    for other in folders:
        cells = other / MARKERS / "cells"
        if not cells.is_dir():
            raise HypError(f"--reuse {other}: no sweep has run there (no {cells})")
        if other.resolve() == runs.resolve():
            continue
        for path in sorted(cells.glob("*.done.json")):
            try:
                record = json.loads(path.read_text())
            except (OSError, ValueError):
                continue
            output = Path(record.get("output", ""))
            if (output.is_dir() and is_complete(output)) or output.is_file():
                found.append(record)
    return found


def match(cell: Cell, runs: Path, finished: list[dict[str, Any]]) -> dict[str, Any] | None:
    """The finished cell `cell` may take, if any: same stage type and config less its output
    path, no inputs, and nothing of its own started in `runs`."""
    output = Path(cell.output)
    if cell.deps or cell.type.aggregate or marker(runs, cell.id, "started").exists() \
            or output.exists() or (cell.folder.is_dir() and any(cell.folder.iterdir())):
        return None
    want = _location_free(cell.config)
    return next((r for r in finished if r.get("type") == cell.stage.type
                 and _location_free(r.get("config", {})) == want), None)


def adopt(cell: Cell, runs: Path, record: dict[str, Any]) -> None:
    """Copy `record`'s output to the cell's (under a temporary name, then renamed, so a killed
    copy never looks finished) and write the cell's done marker."""
    source, target = Path(record["output"]), Path(cell.output)
    target.parent.mkdir(parents=True, exist_ok=True)
    temp = target.with_name(f".{target.name}.reuse-tmp")
    if temp.is_dir():
        shutil.rmtree(temp)
    temp.unlink(missing_ok=True)
    if source.is_dir():
        shutil.copytree(source, temp)
    else:
        shutil.copy2(source, temp)
    temp.rename(target)
    write_json(marker(runs, cell.id, "done"),
               {**record, "id": cell.id, "digest": cell.digest, "output": str(target),
                "config": cell.config, "reused_from": str(source)})
