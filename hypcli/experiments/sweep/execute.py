"""Running one cell: its folder prepared, the stage called, its started and done markers
(RUNS/.sweep/cells/) written; the markers say which cells are finished."""

from __future__ import annotations

import datetime as _dt
import json
import os
import shutil
import socket
import time
from pathlib import Path
from typing import Any

from hypcli.atomic import write_json
from hypcli.errors import HypError
from hypcli.experiments.stages.table import STAGE_TYPES
from hypcli.experiments.sweep.plan import Cell
from hypcli.experiments.sweep.spec import MARKERS
from hypcli.provenance import provenance
from hypcli.runfolder import is_complete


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
    started-marker: a run made by hand, say) is refused, never deleted. `inputs` are the
    upstream cells' results: Ray runs this only once they exist.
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
                         "started": now()})
    folder.mkdir(parents=True, exist_ok=True)
    begin, begin_cpu = time.perf_counter(), time.process_time()
    output = stage.run(job["config"], folder)
    seconds, cpu_seconds = time.perf_counter() - begin, time.process_time() - begin_cpu
    result = {"id": job["id"], "digest": job["digest"], "type": job["type"],
              "output": str(output), "seconds": round(seconds, 3),
              "cpu_seconds": round(cpu_seconds, 3), "host": socket.gethostname(),
              "finished": now()}
    write_json(done, {**result, "config": job["config"], "provenance": provenance()})
    return result


def cell_job(cell: Cell, runs: Path, threads: int = 1) -> dict[str, Any]:
    """What `execute_cell` needs of a planned cell, as plain data a Ray task can carry."""
    return {"id": cell.id, "type": cell.stage.type, "config": cell.config, "folder": str(cell.folder),
            "runs": str(runs), "digest": cell.digest, "cwd": os.getcwd(), "threads": threads}


def now() -> str:
    """The time for markers and records: UTC, to the second."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
