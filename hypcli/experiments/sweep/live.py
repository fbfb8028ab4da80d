"""The sweep's live view in the terminal."""

from __future__ import annotations

import time
from typing import Any

from hypcli.experiments.sweep.plan import LEFT_OUT, Cell
from hypcli.progress import console, format_seconds


class LiveView:
    """A rich live table: per stage, cells done, running, queued and failed, and the time left."""

    def __init__(self, cells: list[Cell], status: dict[int, str], seconds: dict[int, float],
                 enabled: bool) -> None:
        self.cells, self.status, self.seconds = cells, status, seconds
        self.started: dict[str, list[float]] = {}
        self.begin = time.time()
        self.live = None
        if enabled:
            from rich.live import Live

            self.live = Live(self.render(), console=console, refresh_per_second=2)

    def __enter__(self) -> LiveView:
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
        left_out = sum(self.status.get(c.index) == LEFT_OUT for c in self.cells)
        for name in dict.fromkeys(c.stage.name for c in self.cells):
            group = [c for c in self.cells if c.stage.name == name and self.status.get(c.index) != LEFT_OUT]
            if not group:  # a stage --stage did not ask for
                continue
            st = [self.status.get(c.index) for c in group]
            running = sum(s == "queued" and c.id in self.started for s, c in zip(st, group))
            table.add_row(name, str(len(group)), str(st.count("done")), str(st.count("skipped")),
                          str(running), str(st.count("queued") - running),
                          str(st.count("failed") + st.count("blocked")))
        elapsed = time.time() - self.begin
        table.caption = (f"elapsed {format_seconds(elapsed)}, about {format_seconds(self.eta())} left"
                         + (f"; {left_out} cells left out (--stage)" if left_out else ""))
        return table
