"""The Montezuma commands, `hyp montezuma-classifier` (Figure 2) and `hyp montezuma-policy`
(Figures 3 and 4): each runs its grid as sweep cells in this process (`sweep.run_experiment`,
the stage functions of `hyp sweep`, its markers to resume), then writes its tables and figures
from the finished cells."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hypcli.experiments.stages.montezuma import classifier as mzc
from hypcli.experiments.stages.montezuma import policy as mzp
from hypcli.experiments.sweep.experiment import run_experiment
from hypcli.atomic import write_csv
from hypcli.runfolder import RunFolder


def _finished(out: Path, cells: list[Any], fmt: str) -> list[dict[str, Any]]:
    """The results of the planned cells that finished, in the plan's order."""
    rows = {r["key"]: r for r in mzc.read_cells(out / "cells", fmt)}
    return [rows[c.key] for c in cells if c.key in rows]


def run_montezuma_classifier(config: mzc.MontezumaClassifierConfig) -> Path:
    """Run (or continue) the classifier experiment; returns the run folder.

    Finished cells are kept and skipped, so an interrupted run continues where it stopped
    and more seeds can be added later. results.csv and Figure 2 are rewritten at the end.
    """
    from hypcli.experiments.reporting.plots_montezuma import figure2

    config = mzc.check_config(config)

    def finish(out: Path, cells: list[Any]) -> None:
        rows = _finished(out, cells, mzc.CELL_FORMAT)
        write_csv(out / "results.csv", mzc.CSV_COLUMNS,
                  [{**row, "rooms": " ".join(map(str, row["rooms"])),
                    "added_rooms": " ".join(map(str, row["added_rooms"])),
                    "classifier_run": f"cells/{row['key']}/{row['classifier_run']}"} for row in rows])
        figure2(rows, out / "figure2.png")

    return run_experiment(RunFolder(config.out, mzc.EXPERIMENT_FORMAT, mzc.EXPERIMENT_VERSION, mzc.WHAT),
                          mzc.settings(config), mzc.grid_stages(config), force=config.force,
                          finish=finish, threads=config.threads, show_progress=config.show_progress,
                          label="montezuma classifiers")


def run_montezuma_policy(config: mzp.MontezumaPolicyConfig) -> Path:
    """Run (or continue) the policy experiment; returns the run folder.

    Finished cells are kept and skipped, so an interrupted run continues where it stopped.
    results.csv, terminations.csv and Figures 3 and 4 are rewritten at the end.
    """
    from hypcli.experiments.reporting.plots_montezuma import figure3, figure4

    config, used = mzp.check_config(config)

    def finish(out: Path, cells: list[Any]) -> None:
        rows = _finished(out, cells, mzp.OPTION_FORMAT)
        mzp.write_results(out, rows)
        figure3(rows, out / "figure3.png")
        figure4(rows, out / "figure4.png", mzp.figure4_ladder(rows, config.figure4_ladder))

    return run_experiment(RunFolder(config.out, mzp.EXPERIMENT_FORMAT, mzp.EXPERIMENT_VERSION, mzp.WHAT),
                          mzp.settings(config), mzp.grid_stages(config, used), force=config.force,
                          finish=finish, may_differ=mzp.GRID_KEYS, threads=config.threads,
                          show_progress=config.show_progress, label="montezuma options")
