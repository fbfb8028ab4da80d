"""Several seeds of one agent cell in one process: is their option DQN update cheaper batched?

The lever the agent target left open (docs/benchmarks.md): N seeds of a cell run side by side
and make their intra-option DQN updates in one pass. Each seed keeps its own networks and
batch; batching stacks them on a leading seed axis, so the linear layers are `bmm`s and the
tile-id torso finds the distinct neighbourhoods of all seeds in one `unique`. This measures the
best case for it: parameters stored stacked (no stacking or unstacking per update; the linear
weights transposed, so that `bmm` copies none) and one fused Adam over all seeds' parameters,
against today's N updates one after another.

An update is `bench_limit.py`'s tiles-update (15 options x 7 actions, the tile-id torso, batch
32: online forward, target forward without autograd, Huber loss, backward, fused Adam), each
seed on its own 32 + 32 states of a random walk on task 3. Times are CPU seconds per seed and
update (medians of 5 x 20 calls), torch on the thread count printed. The stacked forward's
Q-values are checked against the separate networks' before timing.
Run: .venv/bin/python benchmarks/bench_seed_batch.py [--seeds 1 2 4 8]
"""

from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

import torch
import torch.nn.functional as F

sys.path.insert(0, str(Path(__file__).parent))
from bench_limit import cpu_seconds, doormultikey_states  # noqa: E402
from common import machine_line  # noqa: E402

PARAMETERS = ("torso.conv.weight", "torso.conv.bias", "torso.net.1.weight", "torso.net.1.bias",
              "torso.net.4.weight", "torso.net.4.bias", "heads.weight", "heads.bias")


LINEAR_WEIGHTS = ("torso.net.4.weight", "heads.weight")
"""Stored transposed, (in, out), so that `bmm` reads them without a copy."""


def stacked_parameters(models: list) -> dict[str, torch.Tensor]:
    """The seeds' parameters, each stacked on a new leading axis, as leaf tensors; the linear
    layers' weights transposed."""
    def stacked(name: str) -> torch.Tensor:
        weights = torch.stack([dict(m.named_parameters())[name].detach() for m in models])
        return weights.transpose(1, 2).contiguous() if name in LINEAR_WEIGHTS else weights

    return {name: stacked(name).requires_grad_() for name in PARAMETERS}


def stacked_q(torso, p: dict[str, torch.Tensor], ids: torch.Tensor, n_options: int, n_actions: int) -> torch.Tensor:
    """(N seeds, B, cells, cells) tile ids -> (N, B, options, actions): `MultiHeadQ` on the
    tile-id torso for N parameter sets at once, the same operations with a seed axis."""
    from hypcli.options.networks import digit_weights

    n, b, cells, _ = ids.shape
    base = torso.n_tiles + 1
    span = base ** 9  # a seed's codes sit in their own range, so the distinct neighbourhoods stay per seed
    weight1 = p["torso.conv.weight"].flatten(2) * torso.scale
    embedding = F.relu(torch.baddbmm(p["torso.conv.bias"][:, None], torso.patterns.expand(n, -1, -1),
                                     weight1.transpose(1, 2)))
    table = torch.einsum("nti,noik->nkto", embedding, p["torso.net.1.weight"].flatten(3))
    table = torch.cat([table, table.new_zeros(n, 9, 1, table.shape[-1])], dim=2).flatten(0, 2)
    powers, offsets = digit_weights(base)
    seed = torch.arange(n).repeat_interleave(b)[:, None]
    codes, inverse = torch.unique((torso.neighbours(ids.reshape(n * b, cells, cells)) * powers).sum(-1) + seed * span,
                                  return_inverse=True)
    seed_of = codes // span
    rows = ((codes % span)[:, None] // powers % base + offsets + (seed_of * 9 * base)[:, None]).flatten()
    h = F.relu(p["torso.net.1.bias"].index_select(0, seed_of)
               + table.index_select(0, rows).view(len(codes), 9, -1).sum(1))
    h = h.index_select(0, inverse.flatten()).view(n, b, cells * cells, -1).transpose(2, 3).flatten(2)
    features = F.relu(torch.baddbmm(p["torso.net.4.bias"][:, None], h, p["torso.net.4.weight"]))
    q = torch.baddbmm(p["heads.bias"][:, None], features, p["heads.weight"])
    return q.view(n, b, n_options, n_actions)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 4, 8])
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(machine_line())
    from hypcli.options.learning import MultiHeadQ
    from hypcli.options.networks import GRID_8X8

    most = max(args.seeds)
    states, renderer = doormultikey_states(64 * most)
    ids = torch.from_numpy(renderer.tile_ids(states)).view(most, 64, *renderer.base_ids.shape)
    actions = torch.randint(0, 7, (most, 32, 1, 1)).expand(-1, -1, 15, 1)
    torch.manual_seed(0)
    models = [MultiHeadQ(15, 7, 128, GRID_8X8, renderer.tiles) for _ in range(most)]
    print("per seed and update; today: the seeds' updates one after another; stacked: one update for all")
    for n in args.seeds:
        online = models[:n]
        targets = [copy.deepcopy(m).requires_grad_(False) for m in online]
        optimizers = [torch.optim.Adam(m.parameters(), lr=2.5e-4, fused=True) for m in online]
        params = stacked_parameters(online)
        target_params = {k: v.detach().clone() for k, v in params.items()}
        stacked_optimizer = torch.optim.Adam(params.values(), lr=2.5e-4, fused=True)
        torso = online[0].torso
        separate = torch.stack([m(ids[i, :32]) for i, m in enumerate(online)])
        with torch.no_grad():
            together = stacked_q(torso, params, ids[:n, :32], 15, 7)
        assert torch.allclose(separate, together, rtol=1e-5, atol=1e-6), "the stacked forward is not the same function"

        def today() -> None:
            for i, (model, target, optimizer) in enumerate(zip(online, targets, optimizers)):
                q = model(ids[i, :32]).gather(2, actions[i]).squeeze(2)
                with torch.no_grad():
                    target_q = 0.9 * target(ids[i, 32:]).max(dim=2).values
                loss = F.smooth_l1_loss(q, target_q)
                optimizer.zero_grad()
                loss.backward()
                optimizer.step()

        def stacked() -> None:
            q = stacked_q(torso, params, ids[:n, :32], 15, 7).gather(3, actions[:n]).squeeze(3)
            with torch.no_grad():
                target_q = 0.9 * stacked_q(torso, target_params, ids[:n, 32:], 15, 7).max(dim=3).values
            loss = F.smooth_l1_loss(q, target_q, reduction="none").mean(dim=(1, 2)).sum()  # each seed's own mean
            stacked_optimizer.zero_grad()
            loss.backward()
            stacked_optimizer.step()

        base, batched = cpu_seconds(today) / n, cpu_seconds(stacked) / n
        print(f"{n} seeds: today {base * 1e3:6.2f} ms, stacked {batched * 1e3:6.2f} ms, "
              f"stacked {base / batched:4.2f}x today")


if __name__ == "__main__":
    main()
