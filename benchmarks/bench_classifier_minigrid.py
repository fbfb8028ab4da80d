"""Training throughput of the `minigrid` preset (the authors' network): the convolution path
against the patch lookup (`patch_lookup: true`, `hypcli.classifiers.patches`).

For cnn (1 member, 32 labeled frames a step) and divdis (3 members, 32 labeled + 32 unlabeled
frames a step), two `Trainer`s on the same DoorMultiKey frames run whole epochs in turn, the
convolution path first; each figure is labeled samples per CPU second of this process (the
machine may be shared), the median of --reps epochs. The patch index is built once per run;
its CPU time is printed beside it.
Run: .venv/bin/python benchmarks/bench_classifier_minigrid.py
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from bench_classifiers import frames  # noqa: E402
from common import machine_line  # noqa: E402

from hypcli.classifiers.config import resolve_config  # noqa: E402
from hypcli.classifiers.train import Trainer, TrainingData  # noqa: E402


def trainer(method: str, data: TrainingData, patch_lookup: bool) -> tuple[Trainer, float]:
    """A Trainer of the minigrid preset, and the CPU seconds it took to build."""
    config = resolve_config("minigrid", preset="minigrid", method=method, members=3,
                            patch_lookup=patch_lookup)
    config.subgoals = data.subgoals
    start = time.process_time()
    made = Trainer(config, data)
    return made, time.process_time() - start


def epoch_seconds(run: Trainer) -> float:
    start = time.process_time()
    run.run_epoch(lambda info: None)
    return time.process_time() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--labeled", type=int, default=640, help="labeled frames (an epoch)")
    parser.add_argument("--unlabeled", type=int, default=2048)
    parser.add_argument("--reps", type=int, default=3)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--method", choices=("cnn", "divdis"), action="append",
                        help="only these (repeat for both; default both)")
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    layouts = 3
    obs = np.concatenate([frames((args.labeled + args.unlabeled) // layouts + 1, seed)
                          for seed in range(layouts)])
    obs = obs[np.random.default_rng(0).permutation(len(obs))]
    labels = np.random.default_rng(1).integers(0, 2, (args.labeled, 1)).astype(np.int8)
    data = TrainingData(obs[:args.labeled], labels, ("OpenRedDoor",),
                        unlabeled=obs[args.labeled:args.labeled + args.unlabeled])
    print(f"classifier training, minigrid preset, DoorMultiKey frames of {layouts} layouts, "
          f"{args.labeled} labeled / {args.unlabeled} unlabeled")
    print(machine_line() + f", clock: process CPU time, median of {args.reps} epochs")
    for method, what in (("cnn", "1 member, 32 labeled a step"),
                         ("divdis", "3 members, 32 labeled + 32 unlabeled a step")):
        if args.method and method not in args.method:
            continue
        plain, _ = trainer(method, data, patch_lookup=False)
        lookup, build = trainer(method, data, patch_lookup=True)
        assert lookup.patches is not None
        times: dict[str, list[float]] = {"plain": [], "lookup": []}
        for _ in range(args.reps):
            times["plain"].append(epoch_seconds(plain))
            times["lookup"].append(epoch_seconds(lookup))
        t_plain, t_lookup = (statistics.median(times[k]) for k in ("plain", "lookup"))
        print(f"{method} ({what})")
        print(f"  convolution path : {args.labeled / t_plain:8,.0f} samples/s")
        print(f"  patch lookup     : {args.labeled / t_lookup:8,.0f} samples/s   ratio "
              f"{t_plain / t_lookup:4.2f}x   (index: {len(lookup.patches.patches):,} patches, "
              f"{len(lookup.patches.windows):,} windows, built in {build:.1f} CPU s)")


if __name__ == "__main__":
    main()
