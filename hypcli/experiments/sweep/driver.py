"""`hyp sweep`'s driver: every unfinished cell of a plan as a Ray task, started as its inputs
exist, with the sweep's record (RUNS/.sweep/<spec>.json) rewritten as cells end."""

from __future__ import annotations

import os
import platform
import socket
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hypcli.atomic import write_json, write_text
from hypcli.errors import HypError
from hypcli.experiments.stages.table import RATES
from hypcli.experiments.sweep.execute import cell_job, execute_cell, is_done, now
from hypcli.experiments.sweep.live import LiveView
from hypcli.experiments.sweep.plan import LEFT_OUT, Cell, needed, plan
from hypcli.experiments.sweep.reuse import adopt, finished_cells, match
from hypcli.experiments.sweep.spec import MARKERS, Spec
from hypcli.provenance import provenance


@dataclass
class Outcome:
    """What a sweep did to each cell: status (done, skipped, failed, blocked, or left out by
    `stages`), time, error, and how often it was started (2: retried)."""

    cells: list[Cell]
    status: dict[int, str]
    seconds: dict[int, float]
    errors: dict[int, str]
    attempts: dict[str, int]
    wall_seconds: float
    ray_start_seconds: float
    reused: dict[int, str] = field(default_factory=dict)
    """Cells copied from a --reuse folder (counted as skipped): index -> the output copied."""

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
              show_progress: bool = True, on_settled: Any = None,
              reuse: list[Path] | None = None, stages: list[str] | None = None) -> Outcome:
    """Run every unfinished cell of `spec` on Ray (a local instance unless `address`).

    A cell that a runs folder in `reuse` finished with the same config is copied from there
    (`hypcli.experiments.sweep.reuse`). With `stages`, only the cells of those stages and the
    cells they read from run; the others are left out, untouched, for a later sweep of the
    same spec (their digests do not depend on what ran first). `on_settled(cell, status)` is
    called as each cell ends. Ray is started here and stopped at the end unless it was already
    running in this process.
    """
    import ray

    cells = plan(spec)
    wanted = needed(cells, stages) if stages else None
    runs = spec.runs
    finished = finished_cells(list(reuse or []), runs)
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
        return _drive(spec, cells, show_progress, on_settled, ray_start, begin, finished, wanted)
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
           ray_start: float, begin: float, finished: list[dict[str, Any]],
           wanted: set[int] | None) -> Outcome:
    import ray

    runs = spec.runs
    remote = ray.remote(num_cpus=1, max_retries=1, retry_exceptions=True)(execute_cell)
    tracker = _tracker_class().remote()
    status: dict[int, str] = {}
    seconds: dict[int, float] = {}
    errors: dict[int, str] = {}
    refs: dict[int, Any] = {}
    waiting: list[Cell] = []
    reused: dict[int, str] = {}
    for cell in cells:
        done = is_done(cell, runs)
        if wanted is not None and cell.index not in wanted:  # a finished cell counts as done all the same
            status[cell.index] = "skipped" if done else LEFT_OUT
            continue
        found = None if done else match(cell, runs, finished)
        if found is not None:
            adopt(cell, runs, found)
            reused[cell.index], done = found["output"], True
        if done:
            status[cell.index] = "skipped"
        else:
            waiting.append(cell)
    record = _SweepRecord(spec, cells, ray_start)

    def submit(cell: Cell) -> None:
        job = cell_job(cell, runs)
        upstream = [refs[d] for d in cell.deps if d in refs and status.get(d) != "failed"]
        refs[cell.index] = remote.remote(job, tracker, *upstream)
        status[cell.index] = "queued"

    def settle(cell: Cell, state: str) -> None:
        status[cell.index] = state
        record.write(status, seconds, errors)
        if on_settled is not None:
            on_settled(cell, state)

    view = LiveView(cells, status, seconds, show_progress)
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
                      ray_start, reused)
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
                     "description": spec.description, "started": now(), "machine": machine(),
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
        write_json(self.path, {**self.head, "finished": now() if finished else None,
                               "left_out": sum(status.get(c.index) == LEFT_OUT for c in self.cells),
                               "wall_seconds": round(time.perf_counter() - self.begin, 1),
                               "cpu_seconds": round(sum(seconds.values()), 1), "cells": rows})


def rate_assumptions() -> list[str]:
    """The measured rates the estimates rest on, one line each."""
    return [f"{name.replace('_', ' ')}: {value:,}" for name, value in RATES.items()]
