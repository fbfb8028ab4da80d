"""`hyp eval-classifiers`: accuracy, balanced accuracy, precision and recall of every member.

Metrics are per dataset, per subgoal and per member, at threshold 0.5, over the samples whose
label is known. The true labels of unlabeled files count as held-out evaluation data.

An ensemble is as good as its best hypothesis, since the agent above it chooses among them, and
the agent chooses once per task. So besides the best member on a whole file (pooled over its
tasks), each task of a file (a DoorMultiKey layout seed) gets its own best member, and the
figure reported is the mean over tasks of that member's score ("per-task best"). Members are
picked by balanced accuracy unless asked otherwise (the authors' metric: positives are a
minority, and a member that fires everywhere scores its positive rate in accuracy but only 0.5
in balanced accuracy).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rich.table import Table

from hypcli.atomic import write_json
from hypcli.classifiers.config import DEFAULT_BEST_BY, EvalConfig
from hypcli.classifiers.run import ClassifierRun
from hypcli.errors import HypError
from hypcli.provenance import provenance, sha256

TASK_FIELDS = {"minigrid": "task_seed"}
"""The per-sample state field that names a sample's task, per domain (none: no per-task part)."""


def binary_metrics(prob: np.ndarray, labels: np.ndarray, threshold: float = 0.5) -> dict[str, Any]:
    """Metrics of one member: prob (N,) against labels (N,) in {1, 0, -1 unknown}.

    precision is None when the member predicts no positive, recall when there is none; the
    balanced accuracy is the mean recall over the classes present.
    """
    known = labels >= 0
    y = labels[known] == 1
    pred = prob[known] > threshold
    tp, fp = int((pred & y).sum()), int((pred & ~y).sum())
    fn, tn = int((~pred & y).sum()), int((~pred & ~y).sum())
    n = tp + fp + fn + tn
    tpr = tp / (tp + fn) if tp + fn else None
    tnr = tn / (tn + fp) if tn + fp else None
    present = [r for r in (tpr, tnr) if r is not None]
    return {"n": n, "positives": tp + fn, "tp": tp, "fp": fp, "tn": tn, "fn": fn,
            "accuracy": (tp + tn) / n if n else None,
            "balanced_accuracy": float(np.mean(present)) if present else None,
            "precision": tp / (tp + fp) if tp + fp else None,
            "recall": tpr}


def _best(members: list[dict[str, Any]], key: str) -> int:
    scores = [m[key] if m[key] is not None else -1.0 for m in members]
    return int(np.argmax(scores))


def _mean(values: list[Any]) -> float | None:
    known = [float(v) for v in values if v is not None]
    return float(np.mean(known)) if known else None


def _stderr(values: list[Any]) -> float | None:
    known = [float(v) for v in values if v is not None]
    return float(np.std(known, ddof=1) / np.sqrt(len(known))) if len(known) > 1 else None


def per_task(probs: np.ndarray, labels: np.ndarray, tasks: np.ndarray, best_by: str,
             threshold: float = 0.5) -> dict[str, Any]:
    """One subgoal's members on each task: probs (N, k), labels (N,), tasks (N,) task ids.

    For every task, every member's metrics and the best member by `best_by`; then the mean
    (and standard error) over tasks of the best members' `best_by`, precision and recall.
    """
    rows = []
    for task in np.unique(tasks):
        where = tasks == task
        members = [dict(member=j, **binary_metrics(probs[where, j], labels[where], threshold))
                   for j in range(probs.shape[1])]
        best = _best(members, best_by)
        rows.append({"task": int(task), "n": members[best]["n"],
                     "positives": members[best]["positives"], "best_member": best,
                     "best": members[best], "members": members})
    chosen = [r["best"] for r in rows]
    summary = {"tasks": len(rows), "metric": best_by,
               "mean": _mean([c[best_by] for c in chosen]),
               "stderr": _stderr([c[best_by] for c in chosen]),
               "min": min((c[best_by] for c in chosen if c[best_by] is not None), default=None),
               "precision": _mean([c["precision"] for c in chosen]),
               "recall": _mean([c["recall"] for c in chosen])}
    return {"summary": summary, "tasks": rows}


def evaluate_run(run: ClassifierRun, files: list[Path], best_by: str = DEFAULT_BEST_BY,
                 threshold: float = 0.5) -> dict[str, Any]:
    """The evaluation record of `run` on each file (what the JSON holds)."""
    from hypcli.data.schema import open_dataset

    EvalConfig(best_by=best_by, threshold=threshold)  # refuses a bad metric or threshold
    if not files:
        raise HypError("no data to evaluate on: pass --data FILE (one or more)")
    training = {r.get("sha256"): r.get("used_as") for r in run.data_records()}
    results = []
    for path in files:
        ds = open_dataset(path)
        if ds.domain != run.domain:
            raise HypError(f"{path} is {ds.domain} data but the classifiers are for {run.domain}")
        if tuple(ds.observations.shape[1:]) != run.obs_shape:
            raise HypError(f"{path} has observations of shape {tuple(ds.observations.shape[1:])}, "
                           f"the classifiers take {run.obs_shape}")
        digest = sha256(Path(path))
        probs = run.predict_members(ds.observations)
        field = TASK_FIELDS.get(run.domain)
        tasks = np.asarray(ds.state[field]) if field and field in ds.state else None
        subgoals: dict[str, Any] = {}
        for i, subgoal in enumerate(run.subgoals):
            labels = ds.labels[subgoal]
            members = [dict(member=j, **binary_metrics(probs[:, i, j], labels, threshold))
                       for j in range(run.k)]
            best = _best(members, best_by)
            subgoals[subgoal] = {"members": members, "best_member": best, "best": members[best]}
            if tasks is not None:
                subgoals[subgoal]["per_task"] = per_task(probs[:, i], labels, tasks, best_by,
                                                         threshold)
        results.append({"path": str(path), "sha256": digest, "role": ds.role,
                        "dataset_id": ds.dataset_id, "seeds": list(ds.seeds),
                        "num_samples": len(ds), "used_in_training": training.get(digest),
                        "task_field": field if tasks is not None else None,
                        "subgoals": subgoals})
    return {"run": str(run.path), "domain": run.domain, "method": run.method, "k": run.k,
            "subgoals": list(run.subgoals), "threshold": threshold, "best_by": best_by,
            "datasets": results, "provenance": provenance()}


def _fmt(value: Any) -> str:
    return "-" if value is None else f"{value:.3f}"


def _describe(ds: dict[str, Any]) -> str:
    role = ds["role"]
    used = ds["used_in_training"]
    note = f"; TRAINING DATA ({used})" if used else ("; held out" if role == "unlabeled" else "")
    return f"{ds['path']} ({role}, {ds['num_samples']} states{note})"


def tables(record: dict[str, Any]) -> list[Table]:
    """Rich tables: per member for each dataset, then best member per dataset and subgoal."""
    out = []
    best_by = record["best_by"]
    for ds in record["datasets"]:
        table = Table(title=_describe(ds), caption=f"best: the best member by {best_by}")
        table.add_column("subgoal", no_wrap=True)
        for col in ("m", "n", "pos", "acc", "bal acc", "prec", "recall"):
            table.add_column(col, justify="right")
        table.add_column("")
        for subgoal, entry in ds["subgoals"].items():
            for m in entry["members"]:
                best = m["member"] == entry["best_member"]
                table.add_row(subgoal if m["member"] == 0 else "", str(m["member"]), str(m["n"]),
                              str(m["positives"]), _fmt(m["accuracy"]),
                              _fmt(m["balanced_accuracy"]), _fmt(m["precision"]),
                              _fmt(m["recall"]), "best" if best else "",
                              style="bold" if best else None)
        out.append(table)
    for ds in record["datasets"]:
        name = Path(ds["path"]).name + (" (train)" if ds["used_in_training"] else "")
        entries = [ds["subgoals"][s] for s in record["subgoals"]]
        tasks = entries[0].get("per_task", {}).get("summary", {}).get("tasks")
        summary = Table(title=f"best member per subgoal, {name}" +
                              (f", {tasks} tasks" if tasks else "") +
                              f" ({record['method']}, k={record['k']}, by {best_by})",
                        caption="pooled: the one member best on the whole file; per task: each "
                                "task's own best member, mean over tasks, its s.e. and the worst "
                                "task; prec and recall of the chosen members")
        summary.add_column("subgoal", no_wrap=True)
        for col in ("pooled", "prec", "recall", "per task", "s.e.", "worst", "prec", "recall"):
            summary.add_column(col, justify="right", no_wrap=True, min_width=5)
        for subgoal, entry in zip(record["subgoals"], entries):
            best = entry["best"]
            cells = [_fmt(best[best_by]), _fmt(best["precision"]), _fmt(best["recall"])]
            if "per_task" in entry:
                t = entry["per_task"]["summary"]
                cells += [_fmt(t["mean"]), _fmt(t["stderr"]), _fmt(t["min"]), _fmt(t["precision"]),
                          _fmt(t["recall"])]
            else:
                cells += ["-"] * 5
            summary.add_row(subgoal, *cells)
        out.append(summary)
    return out


def default_json_path(run: ClassifierRun, files: list[Path]) -> Path:
    stems = "+".join(Path(f).stem for f in files)
    return run.path / "eval" / f"{stems[:120]}.json"


def save_json(record: dict[str, Any], path: Path) -> Path:
    write_json(path, record)
    return path
