"""Results pages: everything a report measured, as report.json, and report.md rendered from it.

`hyp report RUNS --out DIR` gathers the tables of RUNS (`page_data`): the claim rows, every
agent run's final reward and first step at 0.8 per task and seed, the classifiers' accuracies
on held-out data, the Montezuma summaries, and a provenance header (spec, git commits, CPU
model, dates, budget). It writes them to DIR/report.json and renders DIR/report.md from that
JSON alone (`render_page`), so a page committed under docs/results/ regenerates byte for byte
from its report.json (`hyp render-page DIR`; tests/test_docs.py checks every committed page).
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from hypcli.errors import HypError
from hypcli.atomic import write_json, write_text
from hypcli.provenance import cpu_model, provenance

FORMAT, VERSION = "hypcli.experiments.pages", 1
PAGE, DATA = "report.md", "report.json"
SOLVED_AT, WINDOW = 0.8, 20  # "steps to 0.8": the first episode end where 20 in a row averaged 0.8
PASS = 0.85  # a run counts as solved at this final mean reward (the target)


# -- gathering ------------------------------------------------------------------------------------

def steps_to(episodes: list[list[float]], level: float = SOLVED_AT, window: int = WINDOW) -> int | None:
    """The env step at which `window` consecutive episodes first averaged `level` (None: never).

    `episodes` are records.json's (end step, reward, ...) rows in order."""
    rewards = np.array([e[1] for e in episodes], dtype=float)
    if len(rewards) < window:
        return None
    means = np.convolve(rewards, np.ones(window) / window, mode="valid")
    hits = np.flatnonzero(means >= level - 1e-12)
    return int(episodes[hits[0] + window - 1][0]) if hits.size else None


def cpu_text(cpu: dict[str, Any] | None) -> str | None:
    """A record's CPU as a page names it: the model, the instruction set torch's kernels use, and
    oneDNN's cap where one was set (ONEDNN_MAX_CPU_ISA); None for a record that names no CPU."""
    if not cpu:
        return None
    cap = f", oneDNN at most {cpu['onednn_max_isa']}" if cpu.get("onednn_max_isa") else ""
    return f"{cpu.get('model')}, torch {cpu.get('torch_capability')}{cap}"


def agent_rows(runs: list[dict[str, Any]], root: Path) -> list[dict[str, Any]]:
    """One row per finished agent run: method (with the settings that make it another line,
    as in Figure 5), task, seed, budget, final reward, steps to 0.8."""
    from hypcli.experiments.reporting.labels import run_label

    rows = []
    for r in runs:
        folder = Path(r["folder"])
        rows.append({"method": run_label(r), "task": int(r["task_seed"]), "seed": int(r["seed"]),
                     "steps": int(r["summary"]["steps"]),
                     "episodes": len(r["records"]["episodes"]),
                     "final_mean_reward": float(r["summary"]["final_mean_reward"]),
                     "steps_to_0.8": steps_to(r["records"]["episodes"]),
                     "folder": str(folder.relative_to(root)) if folder.is_relative_to(root) else str(folder),
                     "git_commit": r.get("provenance", {}).get("git_commit"),
                     "cpu": cpu_text(r.get("provenance", {}).get("cpu"))})
    return sorted(rows, key=lambda row: (row["method"], row["task"], row["seed"]))


def _classifier_seed(run: str) -> int | None:
    try:
        return int(json.loads((Path(run) / "run.json").read_text())["config"]["seed"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def classifier_rows(root: Path) -> list[dict[str, Any]]:
    """Per eval.json under `root` (`hyp eval-classifiers`), dataset and subgoal: the per-task
    best balanced accuracy (mean, s.e., worst task), its precision and recall, and the pooled
    best member's."""
    rows = []
    for path in sorted(Path(root).rglob("eval.json")):
        try:
            record = json.loads(path.read_text())
            datasets = record["datasets"]
        except (OSError, ValueError, KeyError, TypeError):
            continue
        seed = _classifier_seed(record.get("run", ""))
        for ds in datasets:
            for subgoal, entry in ds["subgoals"].items():
                task = entry.get("per_task", {}).get("summary", {})
                rows.append({"method": record["method"], "seed": seed, "members": record["k"],
                             "data": ds.get("dataset_id") or Path(ds["path"]).name,
                             "data_seeds": list(ds.get("seeds", [])), "states": ds["num_samples"],
                             "used_in_training": ds.get("used_in_training"), "subgoal": subgoal,
                             "metric": record.get("best_by", "balanced_accuracy"),
                             "per_task_mean": task.get("mean"), "per_task_se": task.get("stderr"),
                             "worst_task": task.get("min"), "precision": task.get("precision"),
                             "recall": task.get("recall"),
                             "pooled": entry["best"].get(record.get("best_by", "balanced_accuracy"))})
    return rows


def sweep_provenance(sweeps: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """What the page header says of each sweep record: spec, state, budget, machine, commit."""
    out = []
    for record in sweeps:
        m, ray_info = record["machine"], record.get("ray", {})
        work = [c for c in record["cells"] if c.get("type") != "report"]  # a report cell may be this one
        done = sum(c["status"] in ("done", "skipped") for c in work)
        left_out = record.get("left_out", 0)  # cells a `hyp sweep --stage` did not run
        failed = [c for c in record["cells"] if c["status"] in ("failed", "blocked")]
        out.append({
            "spec": record["spec"], "source": record["source"], "vars": record.get("vars", {}),
            "spec_copy": Path(record["_path"]).with_suffix(".yaml").name,
            "finished": (bool(record.get("finished")) and not left_out) or (done == len(work) and not failed),
            "cells": len(work), "done": done, "left_out": left_out,
            "failed": [{"status": c["status"], "id": c["id"], "error": c["error"]} for c in failed],
            "estimated_cpu_hours": record["estimated_cpu_hours"],
            "cpu_hours": record["cpu_seconds"] / 3600, "wall_minutes": record["wall_seconds"] / 60,
            "host": m["host"], "platform": m["platform"], "cpus": m["cpus"],
            "cpu_model": m.get("cpu_model") or cpu_text(record["provenance"].get("cpu")),
            "ray": ray_info.get("version"),
            "nodes": ray_info.get("nodes"), "cluster_cpus": ray_info.get("cluster_cpus"),
            "git_commit": record["provenance"]["git_commit"], "started": record["started"],
            "ended": record.get("finished")})
    return out


def page_data(root: Path, rows: list[Any], figures: list[tuple[str, str]],
              runs: list[dict[str, Any]], sweeps: list[dict[str, Any]],
              classifier: dict[str, Any] | None, policy: dict[str, Any] | None,
              diversity: list[dict[str, Any]] | None,
              selection: list[dict[str, Any]] | None = None) -> dict[str, Any]:
    """Everything the page shows, as plain JSON values (the page is rendered from this alone)."""
    from hypcli.experiments.stages.montezuma.classifier import summarize as summarize_classifier
    from hypcli.experiments.stages.montezuma.policy import summarize as summarize_policy

    agents = agent_rows(runs, Path(root))
    prov = provenance()
    return {
        "format": FORMAT, "version": VERSION, "runs": str(root),
        "written": {"created": prov["created"], "git_commit": prov["git_commit"],
                    "host": prov["host"], "cpu_model": cpu_model(), "versions": prov["versions"]},
        "sweeps": sweep_provenance(sweeps),
        "run_commits": sorted({a["git_commit"] for a in agents if a["git_commit"]}),
        "run_cpus": sorted({a["cpu"] for a in agents if a["cpu"]}),
        "rows": [dict(r.__dict__) for r in rows],
        "agents": agents,
        "classifiers": classifier_rows(Path(root)),
        "montezuma_classifier": summarize_classifier(classifier["cells"]) if classifier else [],
        "montezuma_joined": classifier.get("joined", {}) if classifier else {},
        "montezuma_policy": summarize_policy(policy["cells"]) if policy else [],
        "diversity": diversity or [],
        "selection": selection or [],
        "figures": [{"caption": c, "file": f} for c, f in figures],
    }


def write_page(out: Path, data: dict[str, Any], sweeps: list[dict[str, Any]]) -> Path:
    """Write `out`/report.json, the sweeps' spec copies, and `out`/report.md rendered from the
    JSON as written."""
    out = Path(out)
    if sweeps:
        (out / "specs").mkdir(parents=True, exist_ok=True)
    for record in sweeps:
        spec_copy = Path(record["_path"]).with_suffix(".yaml")
        if spec_copy.is_file():
            shutil.copyfile(spec_copy, out / "specs" / spec_copy.name)
    write_json(out / DATA, data)
    return render_folder(out)


def load_data(folder: Path) -> dict[str, Any]:
    path = Path(folder) / DATA
    try:
        data = json.loads(path.read_text())
    except OSError:
        raise HypError(f"{path}: no report.json (write one with `hyp report RUNS --out {folder}`)") from None
    except ValueError as exc:
        raise HypError(f"{path}: not JSON ({exc})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise HypError(f"{path}: not a results page's data (format {FORMAT})")
    if data.get("version") != VERSION:
        raise HypError(f"{path}: page data version {data.get('version')}, this hypcli reads {VERSION}")
    return data


def render_folder(folder: Path) -> Path:
    """Rewrite `folder`/report.md from `folder`/report.json alone."""
    path = Path(folder) / PAGE
    write_text(path, render_page(load_data(folder)))
    return path


# -- rendering ------------------------------------------------------------------------------------

def _num(value: Any, digits: int = 3) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "-"
    return f"{value:.{digits}f}"


def _steps(value: Any) -> str:
    return "-" if value is None else f"{value:,}"


def _mean_se(values: list[float]) -> str:
    if not values:
        return "-"
    arr = np.asarray(values, dtype=float)
    if len(arr) == 1:
        return f"{arr[0]:.3f} (one run)"
    return f"{arr.mean():.3f} ± {arr.std(ddof=1) / np.sqrt(len(arr)):.3f}"


def _table(head: list[str], body: list[list[str]], align: list[str] | None = None) -> list[str]:
    align = align or ["---"] * len(head)
    return ["| " + " | ".join(head) + " |", "|" + "|".join(align) + "|",
            *("| " + " | ".join(row) + " |" for row in body), ""]


def _header(data: dict[str, Any]) -> list[str]:
    lines = [f"- runs: `{data['runs']}`"]
    for s in data["sweeps"]:
        state = ("finished" if s["finished"] else
                 f"run in part, {s['left_out']} cells left out (--stage)" if s.get("left_out") else
                 "unfinished (killed or running)")
        lines.append(
            f"- spec [`{s['spec']}`](specs/{s['spec_copy']}) ({s['source']}), vars "
            f"`{json.dumps(s['vars'], sort_keys=True)}`: {state}; {s['done']} of {s['cells']} "
            f"cells done (reports aside), {len(s['failed'])} failed")
        lines.append(
            f"  - budget: estimated {s['estimated_cpu_hours']} CPU-h, measured "
            f"{s['cpu_hours']:.2f} CPU-h this invocation, wall {s['wall_minutes']:.1f} min")
        cpu = s["cpu_model"] or f"{data['written']['cpu_model']} (the report's machine; the sweep record names none)"
        lines.append(
            f"  - machine: {s['host']}, {s['platform']}, {s['cpus']} CPUs, CPU {cpu}; Ray "
            f"{s['ray']} ({s['nodes']} node(s), {s['cluster_cpus']} CPUs)")
        lines.append(f"  - git commit `{s['git_commit']}`; started {s['started']}"
                     + (f", ended {s['ended']}" if s["ended"] else ""))
        lines += [f"  - {f['status']}: `{f['id']}`: {f['error']}" for f in s["failed"]]
    if data["run_commits"]:
        lines.append("- agent runs made at git commit(s) "
                     + ", ".join(f"`{c}`" for c in data["run_commits"]))
    if data.get("run_cpus"):
        lines.append("- agent runs made on " + "; ".join(data["run_cpus"]))
    w = data["written"]
    lines.append(f"- report written {w['created']} on {w['host']} (CPU {w['cpu_model']}) at git "
                 f"commit `{w['git_commit']}`; torch {w['versions'].get('torch', '-')}")
    return lines


def _claims(data: dict[str, Any]) -> list[str]:
    rows = data["rows"]
    lines = ["## The paper's claims", ""]
    lines += _table(["claim", "the paper", "our measurement (mean ± standard error)", "verdict"],
                    [[r["claim"], r["paper"], r["measurement"], f"**{r['verdict']}**"] for r in rows])
    lines += ["Criteria (`hypcli/experiments/reporting/report.py`):", ""]
    lines += [f"- {r['claim']}: {r['criterion']}" for r in rows]
    lines += ["", "Figure 5's measure is the final mean reward (last 10% of episodes) of each run; "
              "Figure 6's is the fraction of a hypothesis's terminations (executions it ended "
              "by firing; option timeouts left out) that came where its subgoal truly holds. "
              "Montezuma numbers pool the cells of every results.json with the same settings "
              "(seeds as separate folders).", ""]
    return lines


def _agents(data: dict[str, Any]) -> list[str]:
    agents = data["agents"]
    if not agents:
        return []
    methods = sorted({a["method"] for a in agents}, key=_method_order)
    tasks = sorted({a["task"] for a in agents})
    budgets = sorted({a["steps"] for a in agents})
    lines = ["## Agents: final reward per task and seed", "",
             f"Final mean reward (last 10% of episodes), and in brackets the first env step at "
             f"which {WINDOW} consecutive episodes averaged {SOLVED_AT} (\"-\": never). Budget: "
             f"{' / '.join(f'{b:,}' for b in budgets)} env steps per run.", ""]
    cell = {(a["method"], a["task"], a["seed"]): a for a in agents}
    seeds_of = {t: sorted({a["seed"] for a in agents if a["task"] == t}) for t in tasks}
    body = []
    for m in methods:
        finals = [a["final_mean_reward"] for a in agents if a["method"] == m]
        row = [m]
        for t in tasks:
            row.append(" / ".join(f"{_num(cell[m, t, s]['final_mean_reward'])} "
                                  f"({_steps(cell[m, t, s]['steps_to_0.8'])})"
                                  if (m, t, s) in cell else "not run" for s in seeds_of[t]))
        solved = sum(f >= PASS for f in finals)
        body.append(row + [_mean_se(finals), f"{solved} of {len(finals)}"])
    head = [f"task {t}, seed{'s' * (len(seeds_of[t]) > 1)} {' / '.join(map(str, seeds_of[t]))}"
            for t in tasks]
    lines += _table(["method", *head, "mean ± s.e.", f"runs ≥ {PASS}"], body)
    return lines


def _selection(data: dict[str, Any]) -> list[str]:
    rows = data.get("selection", [])  # pages written before the table existed have none
    if not rows:
        return []
    from hypcli.experiments.reporting.selection import NEEDED

    subgoals = [s for s in NEEDED if any(s in r["subgoals"] for r in rows)]
    lines = ["## Selection per run", "",
             "For each subgoal the task needs: the most chosen member (a planted member's kind, or "
             "its name), ✓ when it is the right one; the share of the run's second-half episodes in "
             "which any member of the subgoal ran; and whether task reward separates its members "
             "there (yes, no, or too few episodes to tell). A subgoal the controller no longer uses "
             "has nothing left to select." + _LEARNED * any("accuracy" in c for r in rows
                                                             for c in r["subgoals"].values()), ""]
    words = {True: "separates", False: "does not separate", None: "too few"}
    body = []
    for r in rows:
        cells = []
        for s in subgoals:
            c = r["subgoals"].get(s)
            cells.append("-" if c is None else
                         f"{c['most_chosen'] or '-'} {'✓' if c['right'] else '✗'}"
                         f"{' (tied)' if c.get('tied') else ''}{_accuracy(c)}, used "
                         f"{_pct(c['late_use'])}, {words[c['separates']]}")
        body.append([r["run"], str(r["task"]), str(r["seed"]), *cells])
    return lines + _table(["run", "task", "seed", *subgoals], body)


_LEARNED = (" For a learned ensemble the most chosen member's balanced accuracy on the run's visited "
            "states follows, and in brackets the best member's when it is not that one.")


def _accuracy(pair: dict[str, Any]) -> str:
    """A learned member's balanced accuracy on the visited states against its subgoal's best."""
    if "accuracy" not in pair:  # planted members are right by construction; older pages lack it
        return ""
    if pair["right"]:
        return f" {pair['accuracy']:.3f}"
    chosen, best = pair["accuracy"], pair["best_accuracy"]
    digits = next((d for d in range(3, 7) if f"{chosen:.{d}f}" != f"{best:.{d}f}"), 6)  # a near tie shows as one
    return f" {chosen:.{digits}f} (best {best:.{digits}f})"


def _pct(value: float | None) -> str:
    return "-" if value is None else f"{100 * value:.0f}%"


def _method_order(method: str) -> tuple[int, str]:
    from hypcli.experiments.reporting.plots import METHOD_ORDER

    return (METHOD_ORDER.index(method) if method in METHOD_ORDER else len(METHOD_ORDER), method)


def _classifiers(data: dict[str, Any]) -> list[str]:
    rows = data["classifiers"]
    if not rows:
        return []
    subgoals = list(dict.fromkeys(r["subgoal"] for r in rows))
    groups: dict[tuple, dict[str, dict[str, Any]]] = {}
    for r in rows:
        key = (r["method"], -1 if r["seed"] is None else r["seed"], r["data"],
               ",".join(map(str, r["data_seeds"])), r["states"], r["used_in_training"])
        groups.setdefault(key, {})[r["subgoal"]] = r
    lines = ["## Classifiers: accuracy on held-out data", "",
             "Per-task best: on each task of the file the member with the best balanced accuracy, "
             "then the mean over tasks, and in brackets the worst task's; pooled: the one member "
             "best over the whole file.", ""]
    body = []
    for (method, seed, name, seeds, states, used), by_subgoal in sorted(
            groups.items(), key=lambda kv: (_method_order(kv[0][0]), *kv[0][1:4])):
        row = [method, "-" if seed < 0 else str(seed), f"{name} (seeds {seeds}; {states:,} states"
               + (f"; TRAINING DATA: {used}" if used else "") + ")"]
        for s in subgoals:
            r = by_subgoal.get(s)
            row.append("-" if r is None else f"{_num(r['per_task_mean'])} ({_num(r['worst_task'])}); "
                                             f"pooled {_num(r['pooled'])}")
        body.append(row)
    lines += _table(["method", "seed", "data", *subgoals], body)
    return lines


def _by_rooms(summary: list[dict[str, Any]], cell: Any) -> list[str]:
    """A method x room-count table of a Montezuma summary; `cell(entry)` writes one entry."""
    counts = sorted({c["n_rooms"] for c in summary})
    methods = sorted({c["method"] for c in summary}, key=_method_order)
    at = {(c["method"], c["n_rooms"]): c for c in summary}
    return _table(["method", *map(str, counts)],
                  [[m, *(cell(at[m, n]) if (m, n) in at else "-" for n in counts)] for m in methods])


def _montezuma(data: dict[str, Any]) -> list[str]:
    lines: list[str] = []
    if data["montezuma_classifier"]:
        joined = "".join(f" {method} at {text}, its only setting here; the others at the settings of "
                         f"Figure 2's row."
                         for method, text in data.get("montezuma_joined", {}).items())
        lines += ["## Montezuma: best-member balanced accuracy against room steps", "",
                  "Mean ± std over seeds (seeds in brackets)." + joined, ""]
        lines += _by_rooms(data["montezuma_classifier"], lambda c: (
            f"{_num(c['best_balanced_accuracy_mean'])} ± {_num(c['best_balanced_accuracy_std'])} "
            f"({c['seeds']})"))
    if data["montezuma_policy"]:
        lines += ["## Montezuma: termination distance against room steps", "",
                  "Mean distance (px) of the options' own terminations to the nearest ladder base, "
                  "mean ± std over the seeds with a termination; then terminations of executions.", ""]
        lines += _by_rooms(data["montezuma_policy"], lambda c: (
            f"{_num(c['mean_distance_mean'], 1)} ± {_num(c['mean_distance_std'], 1)} "
            f"({c['seeds_with_terminations']} of {c['seeds']} seeds); "
            f"{c['terminations']} of {c['executions']}"))
    div = data["diversity"]
    if div:
        lines += ["## Montezuma: the diversity study", "",
                  "Best-member balanced accuracy, mean ± s.e. over seeds; the edge is the per-seed "
                  "difference from cnn; fresh: the same member on a fresh labeled set.", ""]
        lines += _table(["setting", "rooms", "best member", "edge over cnn", "fresh", "edge (fresh)"],
                        [[r["setting"], str(r["n_rooms"]), f"{_num(r['mean'])} ± {_num(r['se'])}",
                          f"{_num(r['advantage_mean'])} ± {_num(r['advantage_se'])}",
                          f"{_num(r.get('confirmed_mean'))} ± {_num(r.get('confirmed_se'))}",
                          f"{_num(r.get('confirmed_advantage_mean'))} ± "
                          f"{_num(r.get('confirmed_advantage_se'))}"] for r in div])
    return lines


def render_page(data: dict[str, Any]) -> str:
    """The page's markdown, from its JSON alone: the same JSON gives the same bytes."""
    lines = ["# hypcli report: the paper's claims, checked", "", *_header(data), "",
             *_claims(data), *_agents(data), *_selection(data), *_classifiers(data), *_montezuma(data)]
    if data["figures"]:
        lines += ["## Figures", ""]
    for f in data["figures"]:
        lines += [f"### {f['caption']}", "", f"![{f['caption']}]({f['file']})", ""]
    return "\n".join(lines)
