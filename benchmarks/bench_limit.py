"""How close the hot steps come to what this CPU can compute: GFLOP/s against a large matmul.

The limit is a 2048x2048 float32 matmul on one thread (the best of 5). Each step's
floating-point operations are counted by torch's `FlopCounterMode` (convolutions and matrix
products, forward and backward), so a step at a fraction f of the limit could be at most 1/f
times faster doing the same arithmetic; only less arithmetic (fewer layers, a lookup instead
of a convolution) goes past that. The steps:
  dqn-update   the intra-option learner's update: a 15-option x 7-action `MultiHeadQ`, batch 32,
               online forward, target forward without autograd, backward, fused Adam
  dqn-act      one greedy forward pass on one frame, without autograd (each greedy env step)
  tiles-update, tiles-act   the same on the tile-id torso (`torso=tiles`), whose counted
               arithmetic is what its lookups leave: the tables and the linear layers
  cnn-step     a `minigrid` preset classifier step: 1 member, 32 labeled frames
  divdis-step  the same with 3 members, 32 labeled + 32 unlabeled frames and the MI term
  linear-*     the three matrix products of the option network's 2,048-to-128 layer at batch 32
               (forward, input gradient, weight gradient), alone: how near the limit the
               update's largest arithmetic can run
Times are CPU seconds of this process (the machine may be shared), medians of 5 x 20 calls
(5 x 4 for the classifier steps).
Run: .venv/bin/python benchmarks/bench_limit.py
"""

from __future__ import annotations

import copy
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from torch.utils.flop_counter import FlopCounterMode

sys.path.insert(0, str(Path(__file__).parent))
from common import machine_line  # noqa: E402


def cpu_seconds(fn: Callable[[], object], calls: int = 20, reps: int = 5) -> float:
    """Median CPU seconds per call of `fn`, after two warm-up calls."""
    fn(), fn()
    times = []
    for _ in range(reps):
        start = time.process_time()
        for _ in range(calls):
            fn()
        times.append((time.process_time() - start) / calls)
    return statistics.median(times)


def flops(fn: Callable[[], object]) -> int:
    with FlopCounterMode(display=False) as counter:
        fn()
    return counter.get_total_flops()


def matmul_limit() -> float:
    """GFLOP/s of a large float32 matmul on this thread count: the best of 5."""
    a, b = torch.randn(2048, 2048), torch.randn(2048, 2048)
    a @ b
    times = []
    for _ in range(5):
        start = time.process_time()
        a @ b
        times.append(time.process_time() - start)
    best = min(times)
    return 2 * 2048 ** 3 / best / 1e9


def doormultikey_states(count: int):
    """`count` states of a random walk on test task 3, and the renderer of its layout."""
    from hypcli.envs.doormultikey import DoorMultiKeyEnv

    env = DoorMultiKeyEnv(task_seed=3)
    env.reset()
    rng = np.random.default_rng(0)
    states = []
    for _ in range(count):
        env.step(int(rng.integers(7)))
        states.append(env.get_state())
    return np.stack(states), env.renderer


def dqn_steps(inputs: torch.Tensor, tiles: np.ndarray | None, prefix: str) -> dict[str, Callable[[], object]]:
    from hypcli.options.learning import MultiHeadQ
    from hypcli.options.networks import GRID_8X8

    torch.manual_seed(0)
    model = MultiHeadQ(15, 7, 128, GRID_8X8, tiles)
    target = copy.deepcopy(model).requires_grad_(False)
    optimizer = torch.optim.Adam(model.parameters(), lr=2.5e-4, fused=True)
    states, next_states, one = inputs[:32], inputs[32:64], inputs[:1]
    actions = torch.randint(0, 7, (32, 1, 1)).expand(-1, 15, 1)

    def update() -> None:
        q = model(states).gather(2, actions).squeeze(2)
        with torch.no_grad():
            target_q = 0.9 * target(next_states).max(dim=2).values
        loss = F.smooth_l1_loss(q, target_q)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()

    def act() -> int:
        with torch.no_grad():
            return int(model(one)[0, 0].argmax())

    return {f"{prefix}-update": update, f"{prefix}-act": act}


def classifier_step(frames: torch.Tensor, members: int) -> Callable[[], None]:
    from hypcli.classifiers.losses import divdis_mutual_information, weighted_cross_entropy
    from hypcli.classifiers.model import EnsembleCNN

    model = EnsembleCNN("minigrid", (3, 84, 84), members, seeds=range(members))
    optimizer = torch.optim.Adam(model.parameters(), lr=2e-4, weight_decay=1e-4, fused=True)
    labeled, unlabeled = frames[:32], frames[32:64]
    y = torch.randint(0, 2, (32, 1)).expand(32, members).contiguous()
    w = torch.ones(members, 2)

    def step() -> None:
        batch = torch.cat([labeled, unlabeled]) if members > 1 else labeled
        out = model(batch)
        loss = weighted_cross_entropy(out[:32], y, w).mean()
        if members > 1:
            loss = loss + 1e-4 * divdis_mutual_information(out[32:].softmax(-1))
        optimizer.zero_grad(set_to_none=True)
        loss.backward()
        optimizer.step()

    return step


def linear_products() -> dict[str, Callable[[], object]]:
    """The 2,048-to-128 layer's products at batch 32, on their own."""
    h, weight, grad, bias = torch.randn(32, 2048), torch.randn(128, 2048), torch.randn(32, 128), torch.randn(128)
    return {"linear-fwd": lambda: torch.addmm(bias, h, weight.t()), "linear-dx": lambda: grad @ weight,
            "linear-dw": lambda: grad.t() @ h}


def main() -> None:
    torch.set_num_threads(1)
    print(machine_line())
    limit = matmul_limit()
    print(f"limit: 2048x2048 float32 matmul, {limit:.1f} GFLOP/s")
    states, renderer = doormultikey_states(64)
    frames = torch.from_numpy(renderer.render(states))
    steps = (dqn_steps(frames, None, "dqn") | dqn_steps(torch.from_numpy(renderer.tile_ids(states)), renderer.tiles, "tiles")
             | {"cnn-step": classifier_step(frames, 1), "divdis-step": classifier_step(frames, 3)}
             | linear_products())
    for name, fn in steps.items():
        calls = 4 if name.endswith("-step") else 200 if name.startswith("linear") else 20  # a classifier step is 10-50x an update
        seconds, count = cpu_seconds(fn, calls=calls), flops(fn)
        rate = count / seconds / 1e9
        print(f"{name:>12}: {seconds * 1e3:7.2f} ms, {count / 1e6:7.1f} MFLOP, {rate:5.1f} GFLOP/s, "
              f"{rate / limit:4.0%} of the limit")


if __name__ == "__main__":
    main()
