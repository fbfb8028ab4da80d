"""A synthetic "ambiguous subgoal" (the paper's Figure 1), built in memory.

Each frame holds one square. Feature A is its position (right half or left half) and feature B
its colour (green or red). In the labeled data both predict the label perfectly (A = B = y); in
the unlabeled data they vary independently; on the held-out "disagreement" data A != B, so a
member's predictions there reveal which feature it follows.

Run as a script, it trains standard and DivDis ensembles over several seeds and reports how
often each covers both features:

    .venv/bin/python tests/classifiers/synthetic_ambiguous.py --seeds 10
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

SIDE, SQUARE = 32, 6


def frames(a: np.ndarray, b: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(N, 3, SIDE, SIDE) uint8: a square at the right (a=1) or left (a=0), green (b=1) or red."""
    n = len(a)
    out = np.zeros((n, 3, SIDE, SIDE), dtype=np.uint8)
    half = SIDE // 2
    for i in range(n):
        x = int(rng.integers(0, half - SQUARE + 1)) + (half if a[i] else 0)
        y = int(rng.integers(0, SIDE - SQUARE + 1))
        out[i, 1 if b[i] else 0, y:y + SQUARE, x:x + SQUARE] = 255
    return out


def ambiguous_data(seed: int = 0, labeled: int = 256, unlabeled: int = 512, test: int = 256):
    """(TrainingData, test frames, test feature A) for the ambiguous subgoal."""
    from hypcli.classifiers import TrainingData

    rng = np.random.default_rng(seed)
    y = rng.integers(0, 2, labeled)
    ua, ub = rng.integers(0, 2, unlabeled), rng.integers(0, 2, unlabeled)
    ta = rng.integers(0, 2, test)
    data = TrainingData(observations=frames(y, y, rng), labels=y[:, None].astype(np.int8),
                        subgoals=("Ambiguous",), unlabeled=frames(ua, ub, rng))
    return data, frames(ta, 1 - ta, rng), ta


def features_followed(probs: np.ndarray, feature_a: np.ndarray, margin: float = 0.9) -> list[str]:
    """For each member (column of probs on disagreement frames): 'A', 'B' or '-' (neither)."""
    out = []
    for j in range(probs.shape[1]):
        agree_a = float(((probs[:, j] > 0.5) == (feature_a == 1)).mean())
        out.append("A" if agree_a >= margin else "B" if agree_a <= 1 - margin else "-")
    return out


def train_ambiguous(method: str, seed: int, out: Path, *, members: int = 2, epochs: int = 12,
                    diversity_weight: float = 10.0, lr: float = 2e-3, data_seed: int = 0):
    """Train one ensemble on the ambiguous data; returns (features followed, run)."""
    from hypcli.classifiers import ClassifierConfig, train_classifiers

    data, test_frames, test_a = ambiguous_data(data_seed)
    config = ClassifierConfig(domain="synthetic", method=method, seed=seed, arch="small",
                              members=members, lr=lr, diversity_weight=diversity_weight, l2=0.0,
                              batch_size=64, unlabeled_batch_size=64, epochs=epochs)
    run = train_classifiers(config, data, out, show_progress=False)
    return features_followed(run.predict(test_frames, "Ambiguous"), test_a), run


def main() -> None:
    import torch

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--members", type=int, default=2)
    parser.add_argument("--epochs", type=int, default=12)
    parser.add_argument("--methods", default="standard,divdis")
    args = parser.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        for method in args.methods.split(","):
            both, start = 0, time.perf_counter()
            for seed in range(args.seeds):
                followed, _ = train_ambiguous(method, seed, Path(tmp) / f"{method}-{seed}",
                                              members=args.members, epochs=args.epochs)
                both += {"A", "B"} <= set(followed)
                print(f"{method} seed {seed}: members follow {' '.join(followed)}", flush=True)
            print(f"{method}: both features covered in {both}/{args.seeds} seeds "
                  f"({time.perf_counter() - start:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
