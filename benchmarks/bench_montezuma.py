"""Montezuma collection speed: hypcli's collector against a collector built on the wrappers.

The baseline plays the DQN-preprocessed gymnasium env (AtariPreprocessing + FrameStack) from
a reset with random actions, resetting on a lost life, and labels every state from the RAM
with the same table: the wrappers' frame stack cannot follow jumps between saved states, so
this is what a wrapper-based collector can do. hypcli's collector (MontezumaSim: the same
preprocessing on the raw ALE) loads rooms, places the player around ladders and restores
states. The note ../shared/notes/montezuma.md reports ~1,500 labeled states/s for its recipe.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from common import machine_line  # noqa: E402

from hypcli.data.collect_montezuma import (MontezumaCollectConfig, _Recorder,  # noqa: E402
                                           collect_montezuma, collect_room, max_states,
                                           resolve_rooms)
from hypcli.envs.ladders import labels  # noqa: E402
from hypcli.envs.montezuma import MontezumaSim, make_montezuma_env, read_player  # noqa: E402

STEPS = 4000


class Clock:
    """Wall and process-CPU seconds of a block: the machine is shared, so CPU time is the
    steadier figure; rates below are per CPU second, wall-clock rates in brackets."""

    def __enter__(self) -> "Clock":
        self.wall, self.cpu = time.perf_counter(), time.process_time()
        return self

    def __exit__(self, *exc: object) -> None:
        self.wall = time.perf_counter() - self.wall
        self.cpu = time.process_time() - self.cpu

    def rate(self, n: float) -> tuple[float, float]:
        return n / self.cpu, n / self.wall


def wrapper_walk(steps: int) -> tuple[tuple[float, float], int]:
    """States/s and positives of a random walk through the wrappers, labeled from RAM."""
    env = make_montezuma_env()
    env.reset(seed=0)
    ale = env.unwrapped.ale
    rng = np.random.default_rng(0)
    stacks = np.empty((steps, 4, 84, 84), np.uint8)
    players = []
    lives = ale.lives()
    with Clock() as clock:
        for i in range(steps):
            obs, _, terminated, truncated, _ = env.step(int(rng.integers(18)))
            stacks[i] = obs
            players.append(read_player(ale.getRAM()))
            if terminated or truncated or ale.lives() < lives:
                env.reset()
    env.close()
    pos = labels(np.array([p.room for p in players]), np.array([p.x for p in players]),
                 np.array([p.y for p in players]), np.array([p.standing for p in players]))
    return clock.rate(steps), int(pos.sum())


def sim_steps(steps: int) -> tuple[float, float]:
    """Agent steps/s of MontezumaSim on the same walk (reset on a lost life), stack copied out."""
    sim = MontezumaSim()
    rng = np.random.default_rng(0)
    with Clock() as clock:
        for _ in range(steps):
            sim.step(int(rng.integers(18)))
            sim.observation()
            if sim.player().lives < 5:
                sim.reset()
    return clock.rate(steps)


def hypcli_collect(config: MontezumaCollectConfig) -> tuple[tuple[float, float], int, int, float]:
    """States/s, states, positives and kept/steps of the collector over its rooms, in memory."""
    sim = MontezumaSim()
    rooms = resolve_rooms(config.rooms, config.unlabeled)
    rec = _Recorder(max_states(rooms, config))
    with Clock() as clock:
        for room in rooms:
            collect_room(sim, room, config, np.random.default_rng([config.seed, room]), rec)
    cols = rec.arrays()
    pos = int(labels(cols["room"], cols["x"], cols["y"], cols["standing"]).sum())
    return clock.rate(len(rec)), len(rec), pos, len(rec) / sim.agent_steps


def _fmt(rate: tuple[float, float]) -> str:
    return f"{rate[0]:7,.0f} states/s [{rate[1]:7,.0f}]"


def main() -> None:
    torch.set_num_threads(1)
    base, base_pos = wrapper_walk(STEPS)
    raw_sim = sim_steps(STEPS)
    config = MontezumaCollectConfig()
    rate, n, pos, kept = hypcli_collect(config)
    with tempfile.TemporaryDirectory() as tmp:
        config.out = Path(tmp) / "m.h5"
        with Clock() as clock:
            result = collect_montezuma(config, show_progress=False)
        end_to_end = clock.rate(sum(s.states for s in result.rooms))
    base_pos_rate = base_pos / STEPS * base[0]
    print(f"collection: Montezuma 4x84x84 uint8 stacks, ClimbDownLadder labels, all 16 ladder rooms "
          f"({n} states, {pos} positive; default options)")
    print(machine_line())
    print("rates per CPU second of this process [per wall-clock second]")
    print(f"  baseline  wrappers, random walk from reset        : {_fmt(base)}"
          f"   positives {base_pos_rate:5,.0f}/s ({base_pos}/{STEPS}, room 1 only)")
    print(f"  hypcli    MontezumaSim, same walk (no labels)     : {_fmt(raw_sim)}"
          f"   ratio {raw_sim[0] / base[0]:4.2f}x")
    print(f"  hypcli    collector, in memory                    : {_fmt(rate)}"
          f"   ratio {rate[0] / base[0]:4.2f}x   positives {pos / n * rate[0]:5,.0f}/s"
          f" (ratio {pos / n * rate[0] / max(base_pos_rate, 1e-9):,.0f}x), kept {kept:.0%} of steps")
    print(f"  hypcli    hyp collect end to end (incl. gzip HDF5) : {_fmt(end_to_end)}"
          f"   ratio {end_to_end[0] / base[0]:4.2f}x")
    print("  reference ../shared/notes/montezuma.md recipe      :   1,500 states/s (reported there, "
          "not measured here)")


if __name__ == "__main__":
    main()
