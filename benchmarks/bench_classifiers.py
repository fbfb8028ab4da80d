"""Classifier throughput: hypcli's batched ensemble against a Python loop over k networks.

Three figures, each beside its baseline, measured in one run on the same DoorMultiKey frames:

1. training samples/s of a 3-member DivDis step (64 labeled + 64 unlabeled frames, cross-
   entropy + the MI term, fused Adam), batched `EnsembleCNN` against 3 separate `nn.Sequential`
   networks run in a loop with the same loss and optimizer;
2. inference frames/s of the 3 members on 256-frame batches, batched against the loop;
3. the time to evaluate all 15 MiniGrid hypotheses (5 subgoals x 3 members) on a batch of 256
   frames — `ClassifierRun.predict_all` against a loop over 15 networks — and on one frame (the
   per-step call an agent makes).

Baseline and hypcli alternate within each repetition and the median is reported, so load on the
machine affects both alike.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from common import machine_line  # noqa: E402

from hypcli.classifiers import ClassifierConfig, TrainingData, train_classifiers  # noqa: E402
from hypcli.classifiers.losses import divdis_mutual_information, weighted_cross_entropy  # noqa: E402
from hypcli.classifiers.model import EnsembleCNN  # noqa: E402
from hypcli.data.collect_minigrid import random_states, systematic_states  # noqa: E402
from hypcli.envs import make_layout  # noqa: E402
from hypcli.envs.render import LayoutRenderer  # noqa: E402


def frames(count: int, seed: int = 0) -> np.ndarray:
    layout = make_layout(seed)
    states = np.concatenate([systematic_states(layout),
                             random_states(layout, count, np.random.default_rng(seed))])
    return LayoutRenderer(layout).render(states[np.random.default_rng(seed).permutation(len(states))
                                                [:count]])


CLOCK: Callable[[], float] = time.perf_counter


def paired(fns: list[Callable[[], None]], reps: int) -> list[float]:
    """Median seconds per call of each fn, alternating them in every repetition."""
    for fn in fns:
        fn()
    times: list[list[float]] = [[] for _ in fns]
    for _ in range(reps):
        for i, fn in enumerate(fns):
            start = CLOCK()
            fn()
            times[i].append(CLOCK() - start)
    return [statistics.median(t) for t in times]


class LoopEnsemble(torch.nn.Module):
    """The baseline: k separate networks, called one after another."""

    def __init__(self, ensemble: EnsembleCNN) -> None:
        super().__init__()
        self.nets = torch.nn.ModuleList(ensemble.member_module(j) for j in range(ensemble.members))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        x = obs.float().div_(255.0)
        return torch.stack([net(x) for net in self.nets], dim=1)


def train_step(model: torch.nn.Module, opt: torch.optim.Optimizer, x: torch.Tensor, u: torch.Tensor,
               y: torch.Tensor, w: torch.Tensor) -> None:
    out = model(torch.cat([x, u]))
    logits, ulogits = out[:len(x)], out[len(x):]
    loss = weighted_cross_entropy(logits, y, w).mean() + \
        1e-4 * divdis_mutual_information(ulogits.softmax(-1))
    opt.zero_grad(set_to_none=True)
    loss.backward()
    opt.step()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arch", default="nature", help="nature (the paper's) or small")
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--reps", type=int, default=5)
    parser.add_argument("--clock", choices=("wall", "cpu"), default="wall",
                        help="cpu: this process's CPU time, which ignores other processes' load "
                             "(with --threads 1 it equals wall time on an idle core)")
    args = parser.parse_args()
    global CLOCK
    if args.clock == "cpu":
        CLOCK = time.process_time
    torch.set_num_threads(args.threads)
    obs = frames(1024)
    k = 3
    print(f"classifiers: {args.arch} CNN on 3x84x84 DoorMultiKey frames")
    print(machine_line() + f", clock {args.clock}, median of {args.reps}")

    # 1. training
    batched = EnsembleCNN(args.arch, (3, 84, 84), k, seeds=range(k))
    loop = LoopEnsemble(batched)
    x, u = torch.from_numpy(obs[:64]), torch.from_numpy(obs[64:128])
    y = torch.randint(0, 2, (64, 1)).expand(64, k).contiguous()
    w = torch.ones(k, 2)
    opt_b = torch.optim.Adam(batched.parameters(), lr=2e-4, weight_decay=1e-4, fused=True)
    opt_l = torch.optim.Adam(loop.parameters(), lr=2e-4, weight_decay=1e-4, fused=True)
    t_loop, t_ours = paired([lambda: train_step(loop, opt_l, x, u, y, w),
                             lambda: train_step(batched, opt_b, x, u, y, w)], args.reps)
    print(f"1. training, DivDis k={k}, labeled samples/s (each step: 64 labeled + 64 unlabeled)")
    print(f"  baseline  loop over {k} networks : {64 / t_loop:10,.0f} samples/s")
    print(f"  hypcli    batched EnsembleCNN  : {64 / t_ours:10,.0f} samples/s   "
          f"ratio {t_loop / t_ours:4.2f}x")

    # 2. inference of k members
    batch = torch.from_numpy(obs[:256])
    batched.eval()
    loop.eval()
    with torch.inference_mode():
        t_loop, t_ours = paired([lambda: loop(batch), lambda: batched(batch)], args.reps)
    print(f"2. inference, {k} members, batches of 256 frames")
    print(f"  baseline  loop over {k} networks : {256 / t_loop:10,.0f} frames/s")
    print(f"  hypcli    batched EnsembleCNN  : {256 / t_ours:10,.0f} frames/s   "
          f"ratio {t_loop / t_ours:4.2f}x")

    # 3. all 15 MiniGrid hypotheses, through a saved and reloaded run
    subgoals = ("CollectBlueKey", "CollectGreenKey", "CollectRedKey", "OpenRedDoor", "GoToGoal")
    data = TrainingData(observations=obs[:64], labels=np.tile(np.array([[0], [1]], np.int8),
                                                              (32, len(subgoals))),
                        subgoals=subgoals)
    config = ClassifierConfig(domain="minigrid", method="standard", arch=args.arch, members=k,
                              epochs=1)
    with tempfile.TemporaryDirectory() as tmp:
        run = train_classifiers(config, data, Path(tmp) / "run", show_progress=False)
    loop15 = LoopEnsemble(run.model).eval()
    one = obs[:1]
    with torch.inference_mode():
        t_loop, t_ours = paired([lambda: loop15(torch.from_numpy(obs[:256])),
                                 lambda: run.predict_all(obs[:256])], args.reps)
        t_loop1, t_ours1 = paired([lambda: loop15(torch.from_numpy(one)),
                                   lambda: run.predict_all(one)], args.reps * 20)
    print(f"3. all {len(subgoals) * k} MiniGrid hypotheses ({len(subgoals)} subgoals x {k})")
    print(f"  baseline  loop over 15 networks, 256 frames : {t_loop * 1e3:8.1f} ms")
    print(f"  hypcli    run.predict_all, 256 frames       : {t_ours * 1e3:8.1f} ms   "
          f"ratio {t_loop / t_ours:4.2f}x")
    print(f"  baseline  loop over 15 networks, 1 frame    : {t_loop1 * 1e3:8.2f} ms")
    print(f"  hypcli    run.predict_all, 1 frame          : {t_ours1 * 1e3:8.2f} ms   "
          f"ratio {t_loop1 / t_ours1:4.2f}x")


if __name__ == "__main__":
    main()
