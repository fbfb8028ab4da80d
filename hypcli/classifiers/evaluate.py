"""`hyp eval-classifiers`: accuracy, balanced accuracy, precision and recall of every member.

Metrics are per dataset, per subgoal and per member, at threshold 0.5, over the samples whose
label is known. The true labels of unlabeled files count as held-out evaluation data. The best
member of a subgoal (by accuracy unless asked otherwise) is the figure the paper plots: an
ensemble is as good as its best hypothesis, since the agent above it chooses among them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from rich.table import Table

from hypcli.classifiers.run import ClassifierRun
from hypcli.errors import HypError
from hypcli.provenance import provenance, sha256, write_json

METRICS = ("accuracy", "balanced_accuracy", "precision", "recall")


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


def evaluate_run(run: ClassifierRun, files: list[Path], best_by: str = "accuracy",
                 threshold: float = 0.5) -> dict[str, Any]:
    """The evaluation record of `run` on each file (what the JSON holds)."""
    from hypcli.data.schema import open_dataset

    if best_by not in METRICS:
        raise HypError(f"unknown metric '{best_by}' for --best-by (known: {', '.join(METRICS)})")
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
        subgoals: dict[str, Any] = {}
        for i, subgoal in enumerate(run.subgoals):
            labels = ds.labels[subgoal]
            members = [dict(member=j, **binary_metrics(probs[:, i, j], labels, threshold))
                       for j in range(run.k)]
            best = _best(members, best_by)
            subgoals[subgoal] = {"members": members, "best_member": best, "best": members[best]}
        results.append({"path": str(path), "sha256": digest, "role": ds.role,
                        "dataset_id": ds.dataset_id, "seeds": list(ds.seeds),
                        "num_samples": len(ds), "used_in_training": training.get(digest),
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
    summary = Table(title=f"best member per subgoal ({record['method']}, k={record['k']}, "
                          f"best by {best_by})")
    summary.add_column("dataset", no_wrap=True)
    for subgoal in record["subgoals"]:
        summary.add_column(subgoal, justify="right")
    summary.add_column("mean", justify="right")
    for ds in record["datasets"]:
        values = [ds["subgoals"][s]["best"][best_by] for s in record["subgoals"]]
        known = [v for v in values if v is not None]
        summary.add_row(Path(ds["path"]).name + (" (train)" if ds["used_in_training"] else ""),
                        *(_fmt(v) for v in values), _fmt(float(np.mean(known)) if known else None))
    out.append(summary)
    return out


def default_json_path(run: ClassifierRun, files: list[Path]) -> Path:
    stems = "+".join(Path(f).stem for f in files)
    return run.path / "eval" / f"{stems[:120]}.json"


def save_json(record: dict[str, Any], path: Path) -> Path:
    write_json(path, record)
    return path
