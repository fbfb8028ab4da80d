"""`hyp inspect`: what a dataset holds, as a table and as a montage of examples."""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np
from rich.table import Table

from hypcli.atomic import save_png
from hypcli.data.schema import SubgoalDataset


def describe(ds: SubgoalDataset) -> list[Table]:
    """Rich tables: the file's metadata, and counts per label."""
    meta = Table(title=f"{ds.path}", show_header=False)
    meta.add_column("field", style="bold")
    meta.add_column("value")
    seeds = Counter(int(s) for s in ds.state["task_seed"]) if "task_seed" in ds.state else {}
    rows = [
        ("dataset id", ds.dataset_id),
        ("domain / role", f"{ds.domain} / {ds.role}"
         + (" (labels are for evaluation only)" if ds.role == "unlabeled" else "")),
        ("env", str(ds.attrs.get("env_id"))),
        ("samples", str(len(ds))),
        ("observations", f"{tuple(ds.observations.shape)} {ds.observations.dtype}"),
        ("seeds", ", ".join(f"{s} ({n})" for s, n in sorted(seeds.items())) or
         ", ".join(map(str, ds.seeds))),
        ("created", str(ds.attrs.get("created"))),
        ("hypcli / commit", f"{ds.attrs.get('hypcli_version')} / {ds.attrs.get('git_commit')}"),
        ("collection config", json.dumps(json.loads(ds.attrs.get("collection_config", "{}")))),
    ]
    for name, value in rows:
        meta.add_row(name, value)
    counts = Table(title="labels")
    for col in ("subgoal", "positive", "negative", "unknown"):
        counts.add_column(col, justify="left" if col == "subgoal" else "right")
    for name in ds.spec.subgoals:
        arr = ds.labels[name]
        counts.add_row(name, str(int((arr == 1).sum())), str(int((arr == 0).sum())),
                       str(int((arr == -1).sum())))
    return [meta, counts]


def _frame_image(obs: np.ndarray) -> np.ndarray:
    """An (H, W, 3) or (H, W) image of one observation; stacks show their last frame."""
    return obs.transpose(1, 2, 0) if obs.shape[0] == 3 else obs[-1]


def save_montage(ds: SubgoalDataset, out: Path, per_class: int = 4, seed: int = 0) -> Path:
    """Save a grid of positive and negative examples per subgoal to a PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(seed)
    subgoals = ds.spec.subgoals
    cols = 2 * per_class
    fig, axes = plt.subplots(len(subgoals), cols, figsize=(1.3 * cols, 1.45 * len(subgoals)),
                             squeeze=False)
    for row, name in enumerate(subgoals):
        for side, value in enumerate((1, 0)):
            pool = np.flatnonzero(ds.labels[name] == value)
            picks = rng.choice(pool, size=min(per_class, len(pool)), replace=False) if len(pool) else []
            for j in range(per_class):
                ax = axes[row, side * per_class + j]
                ax.set_xticks([])
                ax.set_yticks([])
                if j < len(picks):
                    img = _frame_image(ds.observations[picks[j]])
                    ax.imshow(img, cmap="gray" if img.ndim == 2 else None, vmin=0, vmax=255)
                    for spine in ax.spines.values():
                        spine.set_edgecolor("tab:green" if value == 1 else "tab:red")
                        spine.set_linewidth(2)
                else:
                    ax.axis("off")
        axes[row, 0].set_ylabel(name, fontsize=7, rotation=0, ha="right", va="center")
    axes[0, 0].set_title("positive", fontsize=8, loc="left")
    axes[0, per_class].set_title("negative", fontsize=8, loc="left")
    fig.suptitle(f"{ds.dataset_id} ({ds.path.name})", fontsize=9)
    fig.tight_layout()
    return save_png(fig, out, dpi=110)
