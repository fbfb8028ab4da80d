"""What `hyp train-classifiers`, `hyp eval-classifiers` and `hyp saliency` do, past parsing."""

from __future__ import annotations

import contextlib
import json
from dataclasses import replace
from pathlib import Path
from typing import Any

import yaml
from rich.console import Console
from rich.table import Table

from hypcli.classifiers.config import METHODS, PRESET_KEYS, ClassifierConfig, resolve_config
from hypcli.classifiers.run import DATA_FILE, ClassifierRun, read_config, read_run_record
from hypcli.errors import HypError
from hypcli.runfolder import claim_output
from hypcli.settings import default


def _check_method(method: str | None) -> None:
    if method is not None and method not in METHODS:
        raise HypError(f"unknown method '{method}' (known: {', '.join(METHODS)})")


def _recorded_paths(out: Path, used_as: str) -> list[Path]:
    try:
        records = json.loads((out / DATA_FILE).read_text()).get("datasets", [])
    except (OSError, ValueError):
        raise HypError(f"{out}: missing or unreadable {DATA_FILE}") from None
    return [Path(r["absolute_path"]) for r in records if r["used_as"] == used_as]


def train_command(*, labeled: list[Path], unlabeled: list[Path], subgoal: str | None,
                  out: Path | None, settings: dict[str, Any], resume: bool, force: bool,
                  quiet: bool, print_config: bool, console: Console) -> ClassifierRun | None:
    """Resolve the config, open the data, train; returns the finished run (None for
    --print-config). `settings` are the ClassifierConfig fields given on the command line.
    The run folder is checked and locked before any data is read."""
    from hypcli.classifiers.train import load_training_data, train_classifiers

    _check_method(settings.get("method"))
    if resume and out is None:
        raise HypError("--resume needs --out, the run folder to continue")
    if not resume:
        settings = {"method": default(ClassifierConfig, "method"),
                    "seed": default(ClassifierConfig, "seed"), **settings}
    out = out or Path("runs/classifiers") / f"{settings['method']}-s{settings['seed']}"
    with contextlib.ExitStack() as claim:
        if not print_config:
            claim.enter_context(claim_output(out, folder=True))
        if resume:
            read_run_record(out)
            recorded = read_config(out)
            config = replace(recorded, **settings)
            if subgoal is not None and subgoal != "all" and \
                    tuple(s.strip() for s in subgoal.split(",")) != recorded.subgoals:
                raise HypError(f"--resume: --subgoal {subgoal} differs from the run's "
                               f"{','.join(recorded.subgoals)}")
            labeled = labeled or _recorded_paths(out, "labeled")
            unlabeled = unlabeled or _recorded_paths(out, "unlabeled")
            domain, data = load_training_data(labeled, unlabeled, ",".join(recorded.subgoals),
                                              recorded.method)
        else:
            domain, data = load_training_data(labeled, unlabeled, "all" if subgoal is None else subgoal,
                                              settings["method"])
            preset = settings.pop("preset", None)
            config = resolve_config(domain, preset, **settings)
            config.subgoals = data.subgoals
            if unlabeled and not config.uses_unlabeled:
                console.print(f"note: method {config.method} does not use unlabeled data; "
                              f"ignoring {len(unlabeled)} --unlabeled file(s)")
        if print_config:
            console.print(preset_yaml(config), highlight=False, markup=False, soft_wrap=True)
            return None
        replaces = force and not resume and out.exists()
        try:
            run = train_classifiers(config, data, out, resume=resume, force=force,
                                    show_progress=not quiet)
        except KeyboardInterrupt:
            console.print(f"interrupted: the run in {out} is kept as it was" if replaces else
                          f"interrupted: continue with `hyp train-classifiers --resume --out {out}`")
            raise
    console.print(train_summary(run))
    console.print(f"wrote {run.path} ({run.record.get('train_seconds', 0):.1f} s of training)")
    return run


def preset_yaml(config: ClassifierConfig) -> str:
    """The resolved settings as a preset file a user can save, edit and pass to --preset."""
    record = config.to_dict()
    preset = {k: record[k] for k in PRESET_KEYS}
    head = (f"# resolved from preset '{config.preset}' and the command line; save, edit and pass "
            f"with --preset FILE.\n# command-line only: --method {config.method} --seed "
            f"{config.seed} --subgoal {','.join(config.subgoals)}\n")
    return head + yaml.safe_dump(preset, sort_keys=False).rstrip()


def train_summary(run: ClassifierRun) -> Table:
    """Final training-batch accuracy of each member, from the last epoch's metrics."""
    final = run.record.get("final_metrics", {})
    table = Table(title=f"{run.method}: {len(run.subgoals)} subgoal(s) x {run.k} member(s), "
                        f"training accuracy in the last epoch")
    table.add_column("subgoal")
    for j in range(run.k):
        table.add_column(f"member {j}", justify="right")
    table.add_column("ce", justify="right")
    table.add_column("diversity", justify="right")
    for s in run.subgoals:
        accs = [final.get(f"train_acc/{s}/{j}") for j in range(run.k)]
        table.add_row(s, *("-" if a is None else f"{a:.3f}" for a in accs),
                      f"{final.get(f'ce/{s}', float('nan')):.4f}",
                      f"{final.get(f'div/{s}', float('nan')):.4g}")
    return table


def eval_command(run_path: Path, data: list[Path], json_out: Path | None, best_by: str,
                 threshold: float, console: Console) -> Path:
    from hypcli.classifiers import load_classifier_run
    from hypcli.classifiers.evaluate import (EvalConfig, default_json_path, evaluate_run, save_json,
                                             tables)

    EvalConfig(best_by=best_by, threshold=threshold)  # refused before the run is loaded
    run = load_classifier_run(run_path)
    path = json_out or default_json_path(run, data)
    with claim_output(path, folder=False):
        record = evaluate_run(run, data, best_by=best_by, threshold=threshold)
        for table in tables(record):
            console.print(table)
        save_json(record, path)
    console.print(f"wrote {path}")
    return path


def saliency_cmd(run_path: Path, data: Path, out_dir: Path, subgoal: str | None, count: int,
                 indices: str | None, seed: int, smooth: float, console: Console) -> None:
    from hypcli.classifiers import load_classifier_run
    from hypcli.classifiers.saliency import saliency_command

    run = load_classifier_run(run_path)
    subgoals = None if subgoal in (None, "all") else [s.strip() for s in subgoal.split(",")]
    picks = None
    if indices:
        try:
            picks = [int(i) for i in indices.split(",") if i.strip()]
        except ValueError:
            raise HypError(f"cannot read --indices '{indices}': use e.g. 0,5,17") from None
    if smooth < 0:
        raise HypError(f"--smooth must be 0 (raw gradients) or more, not {smooth}")
    for record in saliency_command(run, data, out_dir, subgoals, count, picks, seed, smooth):
        console.print(f"wrote {record['png']} ({len(record['indices'])} examples x {run.k} members)")

