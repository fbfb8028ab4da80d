"""The paper's Figures 5 and 6 from `hyp run-agent` outputs.

Figure 5: mean episode reward over training per method, with a standard-error band over the
runs (seeds and tasks) of that method. Figure 6: for the most and least selected hypothesis
of one subgoal, where its executions terminated, drawn on the task's grid image.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from hypcli.atomic import atomic_path, save_figure, save_png  # noqa: E402
from hypcli.envs.layout import make_layout  # noqa: E402
from hypcli.envs.predicates import MINIGRID_SUBGOALS  # noqa: E402
from hypcli.envs.render import LayoutRenderer  # noqa: E402
from hypcli.errors import HypError  # noqa: E402
from hypcli.experiments.reporting.labels import DIVDIS_WEIGHTS, classifier_setting, run_label  # noqa: E402
from hypcli.runfolder import COMPLETE, loading, read_json  # noqa: E402

LINE_STYLES = {"divdis": "-", "standard": "--", "cnn": "-", "perfect": ":", "planted": "-.",
               "flat-ppo": "-", "flat-dqn": "--"}
"""Each method's line, in plotting order. Dashed and dotted lines over solid ones, so that
methods whose curves coincide (an ensemble whose members all agree, cnn exact on every visited
state) stay visible."""
METHOD_ORDER = tuple(LINE_STYLES)
RUN_PLACE = ("out", "force", "resume")
"""Settings of a run that say where and how it was started, not what it computed."""


def find_agent_runs(root: Path) -> list[dict[str, Any]]:
    """Every finished `hyp run-agent` output under `root`: its run.json plus records and folder.

    A run still training (or killed) has checkpointed records too; it is left out, since its
    final reward is not final. A run whose config equals an earlier one's but for its folder (a
    `--reuse` copy that two sweeps' cells share) is the same run, and counts once.
    """
    if not Path(root).is_dir():
        raise HypError(f"{root}: no such folder")
    runs, seen = [], set()
    for meta in sorted(Path(root).rglob("run.json")):
        data = read_json(meta, "run record")
        if not isinstance(data, dict) or data.get("stage") != "run-agent" \
                or data.get("status") != COMPLETE or not (meta.parent / "records.json").is_file():
            continue
        config = {k: v for k, v in data.get("config", {}).items() if k not in RUN_PLACE}
        same = json.dumps([data.get("method"), data.get("task_seed"), data.get("seed"), config], sort_keys=True)
        if same in seen:
            continue
        seen.add(same)
        data["records"] = read_json(meta.parent / "records.json", "records file")
        data["folder"] = meta.parent
        data["classifier_changes"] = classifier_changes(data)
        with loading(meta.parent, "a complete `hyp run-agent` output"):  # the fields used below
            rec, summary = data["records"], data["summary"]
            float(summary["steps"]) + float(summary["final_mean_reward"])
            int(data["task_seed"]) + int(data["seed"]) + int(data["config"]["grid_size"])
            numbers = [float(summary["final_mean_reward"]),
                       *(float(x) for e in rec["episodes"] for x in e[:2])]
            if not all(map(math.isfinite, numbers)):
                raise HypError(f"{meta.parent}: the records hold a non-finite reward or step "
                               f"({next(x for x in numbers if not math.isfinite(x))}); the run "
                               f"is damaged")
            if len(rec["skills"]) != len(rec["choices"]) or data["method"] not in METHOD_ORDER:
                raise ValueError("skills, choices or method do not fit")
        runs.append(data)
    if not runs:
        raise HypError(f"no `hyp run-agent` outputs under {root}")
    return runs


def classifier_changes(run: dict[str, Any]) -> dict[str, float]:
    """The DivDis weights of a divdis run's classifiers that differ from their preset's ({} when
    none do, or the classifier run cannot be read): `labels.classifier_setting` names them."""
    from hypcli.classifiers.config import load_preset

    folder = run.get("config", {}).get("classifiers")
    if run.get("method") != "divdis" or not folder:
        return {}
    try:
        config = json.loads((Path(folder) / "run.json").read_text())["config"]
        preset = load_preset(config["preset"] or config["domain"], config["domain"])
    except (OSError, ValueError, KeyError, TypeError, HypError):
        return {}
    return {field: config[field] for _, field in DIVDIS_WEIGHTS
            if field in config and config[field] != getattr(preset, field)}


def reward_curve(episodes: list[list[float]], grid: np.ndarray, window: float) -> np.ndarray:
    """Mean reward of the episodes that ended in (x - window, x], for each x of `grid`.

    Points with no episode in their window keep the previous value (0 before the first).
    """
    ends = np.array([e[0] for e in episodes], dtype=float)
    rewards = np.array([e[1] for e in episodes], dtype=float)
    curve, last = np.zeros(len(grid)), 0.0
    for i, x in enumerate(grid):
        inside = (ends > x - window) & (ends <= x)
        if inside.any():
            last = float(rewards[inside].mean())
        curve[i] = last
    return curve


def figure5(runs: list[dict[str, Any]], out: Path, points: int = 50) -> tuple[Path, list[dict[str, Any]]]:
    """Reward over training per method, mean and standard error over runs; also a CSV."""
    steps = max(r["summary"]["steps"] for r in runs)
    grid = np.linspace(steps / points, steps, points)
    window = steps / 10
    methods = sorted({run_label(r): METHOD_ORDER.index(r["method"]) for r in runs}.items(),
                     key=lambda item: (item[1], item[0]))
    fig, ax = plt.subplots(figsize=(7, 4.2))
    table = []
    for method, order in methods:
        curves = np.stack([reward_curve(r["records"]["episodes"], grid, window)
                           for r in runs if run_label(r) == method])
        mean = curves.mean(axis=0)
        se = curves.std(axis=0, ddof=1) / np.sqrt(len(curves)) if len(curves) > 1 else np.zeros_like(mean)
        ax.plot(grid, mean, LINE_STYLES[METHOD_ORDER[order]], label=f"{method} (n={len(curves)})")
        ax.fill_between(grid, mean - se, mean + se, alpha=0.2)
        finals = [r["summary"]["final_mean_reward"] for r in runs if run_label(r) == method]
        table.append({"method": method, "runs": len(curves), "final_mean_reward": float(np.mean(finals)),
                      "final_se": float(np.std(finals, ddof=1) / np.sqrt(len(finals))) if len(finals) > 1 else 0.0,
                      "tasks": sorted({int(r["task_seed"]) for r in runs if run_label(r) == method})})
    ax.set_xlabel("env steps")
    ax.set_ylabel(f"episode reward (mean over last {window:.0f} steps)")
    ax.set_title("DoorMultiKey, held-out tasks: reward over training (band: standard error)")
    ax.legend(fontsize=8)
    path = save_figure(fig, Path(out) / "figure5.png", {"methods": table})
    with atomic_path(Path(out) / "figure5.csv") as tmp, open(tmp, "w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=["method", "runs", "final_mean_reward", "final_se", "tasks"])
        writer.writeheader()
        writer.writerows(table)
    return path, table


def check_names(subgoal: str, method: str | None) -> None:
    """Figure 6's subgoal and method must be known names."""
    if subgoal not in MINIGRID_SUBGOALS:
        raise HypError(f"unknown subgoal '{subgoal}' (known: {', '.join(MINIGRID_SUBGOALS)})")
    if method is not None and method not in METHOD_ORDER:
        raise HypError(f"unknown method '{method}' (known: {', '.join(METHOD_ORDER)})")


def figure6_run(runs: list[dict[str, Any]], subgoal: str = "CollectRedKey",
                method: str | None = None
                ) -> tuple[dict[str, Any], list[int], dict[str, np.ndarray]]:
    """The run Figure 6 draws, the indices of its hypotheses of `subgoal` and its
    terminations; HypError when the names are unknown, no run has such hypotheses or the
    terminations file is damaged."""
    check_names(subgoal, method)
    candidates = [r for r in runs if (method is None and r["method"] in ("divdis", "standard"))
                  or r["method"] == method]
    if not candidates:
        raise HypError(f"no run of method {method or 'divdis/standard'} to draw Figure 6 from")
    run = sorted(candidates, key=lambda r: (METHOD_ORDER.index(r["method"]), classifier_setting(r) != "",
                                            r["task_seed"], r["seed"]))[0]
    idx = [i for i, name in enumerate(run["records"]["skills"]) if name.startswith(subgoal + "/")]
    if not idx:
        raise HypError(f"the {run['method']} run has no hypotheses for subgoal '{subgoal}'")
    path = Path(run["folder"]) / "terminations.npz"
    with loading(path, "a terminations file"):
        with np.load(path) as npz:
            term = {k: npz[k] for k in ("skill", "x", "y", "fired", "truth")}
    return run, idx, term


def most_and_least_chosen(idx: list[int], choices: np.ndarray) -> tuple[int, int]:
    """The most and the least chosen of the skills `idx` (ties: the lower index)."""
    order = sorted(idx, key=lambda i: (-choices[i], i))
    return order[0], order[-1]


def own_terminations(term: dict[str, np.ndarray], skill: int) -> np.ndarray:
    """Mask of the executions of `skill` that its hypothesis ended by firing (not the timeout)."""
    return (term["skill"] == skill) & (term["fired"] == 1)


def figure6(runs: list[dict[str, Any]], out: Path, subgoal: str = "CollectRedKey",
            method: str | None = None) -> Path:
    """Termination positions of the most and least chosen hypothesis of `subgoal` in one run."""
    run, idx, term = figure6_run(runs, subgoal, method)
    skills, choices = run["records"]["skills"], np.array(run["records"]["choices"])
    picks = list(zip(("most", "least"), most_and_least_chosen(idx, choices)))
    layout = make_layout(int(run["task_seed"]), int(run["config"]["grid_size"]))
    renderer = LayoutRenderer(layout)
    image = renderer.render(layout.start_state()[None])[0].transpose(1, 2, 0)
    ts, pad = renderer.tile_size, renderer.pad
    rng = np.random.default_rng(0)
    fig, axes = plt.subplots(1, 2, figsize=(8, 4.3))
    for ax, (label, i) in zip(axes, picks):
        mask = own_terminations(term, i)
        x, y, truth = term["x"][mask], term["y"][mask], term["truth"][mask].astype(bool)
        px = pad + (x + 0.5) * ts + rng.uniform(-3, 3, len(x))
        py = pad + (y + 0.5) * ts + rng.uniform(-3, 3, len(y))
        ax.imshow(image)
        ax.scatter(px[truth], py[truth], s=8, c="lime", edgecolors="black", linewidths=0.3,
                   label="subgoal true")
        ax.scatter(px[~truth], py[~truth], s=8, c="magenta", edgecolors="black", linewidths=0.3,
                   label="subgoal false")
        ax.set_title(f"{label} chosen: {skills[i]}\nchosen {choices[i]}x, fired in {int(mask.sum())} of "
                     f"{int((term['skill'] == i).sum())} executions",
                     fontsize=9)
        ax.axis("off")
    axes[0].legend(fontsize=7, loc="lower left")
    fig.suptitle(f"{run['method']} on task {run['task_seed']}, seed {run['seed']}: "
                 f"where {subgoal} hypotheses terminated", fontsize=10)
    fig.tight_layout()
    path = Path(out) / "figure6.png"
    save_png(fig, path, dpi=120)
    return path


def make_figures(root: Path | list[Path], out: Path, subgoal: str = "CollectRedKey",
                 method: str | None = None) -> tuple[list[Path], list[dict[str, Any]]]:
    """Figure 5 always; Figure 6 when a run with several hypotheses per subgoal exists, and its
    selection panel (with selection.json) where such runs have what selection is scored by;
    the K figure when planted runs exist; the controller's choices when runs over options
    exist. `root` is a folder of agent runs, or a list of them."""
    from hypcli.experiments.reporting.selection import (choices_figure, k_figure, selection_figure,
                                                        selection_table, write_selection)

    check_names(subgoal, method)
    runs = [run for folder in (root if isinstance(root, list) else [root])
            for run in find_agent_runs(folder)]
    with_figure6 = method is not None or any(r["method"] in ("divdis", "standard") for r in runs)
    if with_figure6:  # refuse before anything is written
        figure6_run(runs, subgoal, method)
    Path(out).mkdir(parents=True, exist_ok=True)
    path5, table = figure5(runs, out)
    paths = [path5]
    if with_figure6:
        paths.append(figure6(runs, out, subgoal=subgoal, method=method))
    selection = selection_table(runs)
    if selection:
        write_selection(selection, out)
        paths += [p for p in (selection_figure(selection, out),) if p is not None]
    paths += [found[0] for found in (k_figure(runs, out),) if found is not None]
    paths += [p for p in (choices_figure(runs, out),) if p is not None]
    return paths, table
