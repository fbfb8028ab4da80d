"""`hyp saliency`: input-gradient saliency of each member (the paper's Figure 7).

For a frame x in [0, 1] and a member h, the map is d(logit_1 - logit_0)/dx summed over the
colour (or stacked-frame) channels: positive where brightening a pixel raises the member's
belief that the subgoal holds, negative where it lowers it. All members of a subgoal get their
gradients in one backward pass, each from its own copy of the input. Maps are drawn over the
frame in two colours, red for positive and blue for negative attributions.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import torch

from hypcli.atomic import atomic_path, save_png, write_json
from hypcli.classifiers.run import ClassifierRun
from hypcli.errors import HypError


def saliency_maps(run: ClassifierRun, obs_uint8: np.ndarray, subgoal: str
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(maps (N, k, H, W) float32 signed gradients, probabilities (N, k)) for `subgoal`."""
    s = run.subgoals.index(subgoal) if subgoal in run.subgoals else None
    if s is None:
        raise HypError(f"the classifier run has no subgoal '{subgoal}' "
                       f"(it has {', '.join(run.subgoals)})")
    obs = run._check(obs_uint8)
    model = run.model.select(range(s * run.k, (s + 1) * run.k)).eval()
    x = torch.from_numpy(obs).float().div_(255.0)
    x = x[:, None].expand(-1, run.k, *x.shape[1:]).clone().requires_grad_(True)
    logits = model.forward_float(x)                          # (N, k, 2), member j on x[:, j]
    (logits[..., 1] - logits[..., 0]).sum().backward()
    assert x.grad is not None
    maps = x.grad.sum(2).numpy().astype(np.float32)          # (N, k, H, W)
    return maps, logits.detach().softmax(-1)[..., 1].numpy()


def pick_examples(labels: np.ndarray | None, count: int, seed: int = 0) -> np.ndarray:
    """`count` indices, half positive and half negative where labels allow, in a fixed order."""
    rng = np.random.default_rng(seed)
    if labels is None:
        raise HypError("no labels to pick examples from; pass --indices")
    pos, neg = np.flatnonzero(labels == 1), np.flatnonzero(labels == 0)
    n_pos = min(len(pos), (count + 1) // 2)
    n_neg = min(len(neg), count - n_pos)
    n_pos = min(len(pos), count - n_neg)
    picks = np.concatenate([rng.choice(pos, n_pos, replace=False) if n_pos else [],
                            rng.choice(neg, n_neg, replace=False) if n_neg else []])
    return picks.astype(np.int64)


def smooth(sal: np.ndarray, sigma: float) -> np.ndarray:
    """A Gaussian blur of an (H, W) map, for display: raw input gradients are speckled at the
    pixel level, and the features an image classifier uses are tens of pixels wide."""
    if sigma <= 0:
        return sal
    radius = int(3 * sigma)
    taps = np.exp(-0.5 * (np.arange(-radius, radius + 1) / sigma) ** 2)
    taps /= taps.sum()
    padded = np.pad(sal, radius, mode="constant")
    rows = np.apply_along_axis(np.convolve, 1, padded, taps, mode="valid")
    return np.apply_along_axis(np.convolve, 0, rows, taps, mode="valid")


def _frame(obs: np.ndarray) -> np.ndarray:
    """An (H, W, 3) float image of one observation in [0, 1]; stacks show their last frame."""
    if obs.shape[0] == 3:
        return obs.transpose(1, 2, 0) / 255.0
    grey = obs[-1] / 255.0
    return np.repeat(grey[..., None], 3, axis=2)


def overlay(obs: np.ndarray, sal: np.ndarray, scale: float) -> np.ndarray:
    """The frame, dimmed to grey, under red (positive) and blue (negative) attributions."""
    base = _frame(obs).mean(2, keepdims=True) * 0.55 + 0.1
    img = np.repeat(base, 3, axis=2)
    strength = np.clip(np.abs(sal) / max(scale, 1e-12), 0.0, 1.0)[..., None]
    colour = np.where((sal > 0)[..., None], np.array([0.9, 0.1, 0.1]), np.array([0.1, 0.3, 0.95]))
    return img * (1 - strength) + colour * strength


def save_saliency(run: ClassifierRun, obs: np.ndarray, labels: np.ndarray | None,
                  indices: np.ndarray, subgoal: str, out: Path, title: str,
                  sigma: float = 1.5) -> dict[str, Any]:
    """One PNG per subgoal: a row per example (the frame, then each member's map), and the raw
    maps beside it as .npz."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    maps, probs = saliency_maps(run, obs[indices], subgoal)
    rows, cols = len(indices), run.k + 1
    fig, axes = plt.subplots(rows, cols, figsize=(1.6 * cols, 1.7 * rows), squeeze=False)
    for r, idx in enumerate(indices):
        ax = axes[r, 0]
        ax.imshow(_frame(obs[idx]))
        label = "?" if labels is None else {1: "holds", 0: "does not hold", -1: "unknown"}[
            int(labels[idx])]
        ax.set_title(f"#{idx}: {label}", fontsize=7)
        for j in range(run.k):
            sal = smooth(maps[r, j], sigma)
            scale = float(np.percentile(np.abs(sal), 99.5)) or float(np.abs(sal).max())
            axes[r, j + 1].imshow(overlay(obs[idx], sal, scale))
            axes[r, j + 1].set_title(f"member {j}: p={probs[r, j]:.2f}", fontsize=7)
        for ax in axes[r]:
            ax.set_xticks([])
            ax.set_yticks([])
    fig.suptitle(f"{subgoal} ({run.method}): red raises, blue lowers p(holds) — {title}",
                 fontsize=8)
    fig.tight_layout()
    out = save_png(fig, out, dpi=100)
    raw = out.with_suffix(".npz")
    with atomic_path(raw) as tmp, open(tmp, "wb") as f:
        np.savez_compressed(f, maps=maps, probabilities=probs, indices=np.asarray(indices))
    return {"subgoal": subgoal, "png": str(out), "maps": str(raw),
            "indices": [int(i) for i in indices],
            "probabilities": probs.round(4).tolist(),
            "labels": None if labels is None else [int(labels[i]) for i in indices]}


def saliency_command(run: ClassifierRun, data: Path, out_dir: Path, subgoals: list[str] | None,
                     count: int, indices: list[int] | None, seed: int = 0,
                     sigma: float = 1.5) -> list[dict[str, Any]]:
    """Write DIR/<subgoal>.png for each subgoal and DIR/saliency.json; returns the records."""
    from hypcli.data.schema import open_dataset

    ds = open_dataset(data)
    if ds.domain != run.domain:
        raise HypError(f"{data} is {ds.domain} data but the classifiers are for {run.domain}")
    wanted = subgoals or list(run.subgoals)
    for s in wanted:
        if s not in run.subgoals:
            raise HypError(f"the classifier run has no subgoal '{s}' (it has {', '.join(run.subgoals)})")
    if indices is not None:
        bad = [i for i in indices if not 0 <= i < len(ds)]
        if bad:
            raise HypError(f"index {bad[0]} out of range: {data} has {len(ds)} states")
    records = []
    for s in wanted:
        labels = ds.labels.get(s)
        picks = np.asarray(indices, dtype=np.int64) if indices is not None \
            else pick_examples(labels, count, seed)
        if len(picks) == 0:
            raise HypError(f"{data} has no labeled examples of {s} to show; pass --indices")
        records.append(save_saliency(run, ds.observations, labels, picks, s,
                                     Path(out_dir) / f"{s}.png", Path(data).name, sigma))
    write_json(Path(out_dir) / "saliency.json", {"run": str(run.path), "data": str(data),
                                                "maps": records})
    return records
