"""Running a grid of cells in this process, without Ray: the experiment commands' folders
(the Montezuma commands), with the same stage functions, markers and resume as `hyp sweep`."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from hypcli.atomic import remove_stale_temps, write_json
from hypcli.experiments.sweep.execute import cell_job, execute_cell, is_done, marker
from hypcli.experiments.sweep.plan import Cell, plan
from hypcli.experiments.sweep.spec import Spec, parse_spec
from hypcli.progress import console, format_seconds, progress_bar
from hypcli.runfolder import RunFolder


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
            execute_cell(cell_job(cell, spec.runs, threads), None)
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
