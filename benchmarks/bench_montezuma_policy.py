"""Option-DQN speed and memory on Montezuma's 4x84x84 stacks: the frame replay against pfrl's
stock PrioritizedReplayBuffer holding full stacks.

Both variants run the same pfrl DQN (the demo's small Q-network, LinearDecayEpsilonGreedy,
update every 4 steps, batch 32) on the same episodes: MontezumaSim from room 1's left ladder
top, cut after 60 steps or on a lost life. The only difference is what the agent observes: a
stack handle (hypcli.options.frame_replay) or the (4, 84, 84) stack itself. Each variant runs
in its own process, so peak RSS is its own; a second pair of processes only fills a replay
of FILL transitions (no network) to show how memory scales. Rates are per CPU second (the
machine is shared), wall-clock rates in brackets.

    .venv/bin/python benchmarks/bench_montezuma_policy.py
"""

from __future__ import annotations

import json
import resource
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch

sys.path.insert(0, str(Path(__file__).parent))
from common import machine_line  # noqa: E402

STEPS = 2500
FILL = 10_000
START = 500


class FullStacks:
    """The baseline's `Frames`: the agent observes whole stacks, kept by pfrl's own replay."""

    states_repeat = False

    def __init__(self, arch: str) -> None:
        self.arch = arch

    def render(self, states):
        return np.asarray(states)

    def q_network(self, n_actions: int, hidden: int):
        from hypcli.options.networks import stack_q_network

        return stack_q_network(n_actions, self.arch, hidden)

    def replay(self, capacity: int):
        from hypcli.options.pfrl_util import import_pfrl

        return import_pfrl().replay_buffers.PrioritizedReplayBuffer(capacity=capacity)

    def batch_states(self, replay):
        from hypcli.options.pfrl_util import import_pfrl

        return import_pfrl().utils.batch_states


def _episodes(lean: bool, steps: int, agent=None, replay=None):
    """Run `steps` option steps; with an agent, act/observe through it, else append random
    transitions to `replay` directly."""
    from hypcli.envs.ladders import LADDERS
    from hypcli.envs.montezuma import START_LIVES, MontezumaSim

    sim, ladder, rng = MontezumaSim(), LADDERS[0], np.random.default_rng(0)
    done = 0
    while done < steps:
        sim.load_room(ladder.top_room)
        sim.place(*ladder.top, settle=4)
        obs = sim.observation()
        state = replay.frames.start(obs) if lean else obs
        for t in range(1, 61):
            action = int(agent.act(state)) if agent is not None else int(rng.integers(18))
            sim.step(action)
            obs = sim.observation()
            nxt = replay.frames.advance(obs) if lean else obs
            p = sim.player()
            died = p.dying or p.lives < START_LIVES
            done += 1
            cut = t == 60 or done == steps
            if agent is not None:
                agent.observe(nxt, 0.0, died, cut)
            else:
                replay.append(state, action, 0.0, nxt, is_state_terminal=died)
            state = nxt
            if died or cut:
                break
    sim.close()


def _replay_bytes(lean: bool, replay) -> float:
    """Bytes the stored transitions hold in observations, per transition."""
    if lean:
        frames = min(replay.frames.next_id, replay.frames.capacity) * replay.frames.frames[0].nbytes
        return frames / len(replay)
    arrays = {}
    for item in replay.memory.data:
        for key in ("state", "next_state"):
            arrays[id(item[0][key])] = item[0][key].nbytes
    return sum(arrays.values()) / len(replay)


def child(mode: str, lean: bool) -> dict:
    torch.set_num_threads(1)
    from hypcli.experiments.stages.montezuma.policy import MontezumaPolicyConfig
    from hypcli.options.frame_replay import FrameReplayBuffer
    from hypcli.options.frames import StackFrames
    from hypcli.options.dqn import make_dqn
    from hypcli.options.pfrl_util import import_pfrl

    pfrl = import_pfrl()
    pfrl.utils.set_random_seed(0)
    rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    if mode == "train":
        from dataclasses import replace

        dqn = replace(MontezumaPolicyConfig(scale="demo").dqn(), replay_start_size=START,
                      replay_size=STEPS, epsilon_decay_steps=STEPS)
        agent = make_dqn(dqn, 18, StackFrames(dqn.replay_size, "small") if lean else FullStacks("small"))
        replay = agent.replay_buffer
        n = STEPS
    else:
        replay = FrameReplayBuffer(capacity=FILL) if lean else \
            pfrl.replay_buffers.PrioritizedReplayBuffer(capacity=FILL)
        agent, n = None, FILL
    wall, cpu = time.perf_counter(), time.process_time()
    _episodes(lean, n, agent, replay)
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return {"steps_per_cpu_s": n / cpu, "steps_per_wall_s": n / wall, "transitions": len(replay),
            "bytes_per_transition": _replay_bytes(lean, replay), "peak_rss_mb": peak / 1024,
            "rss_growth_mb": (peak - rss0) / 1024,
            "updates": int(agent.optim_t) if agent is not None else 0}


def run(mode: str, lean: bool) -> dict:
    out = subprocess.run([sys.executable, __file__, "--child", mode, str(int(lean))],
                         capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    torch.set_num_threads(1)
    print(machine_line())
    print(f"option DQN, {STEPS} steps (replay start {START}, small Q-network), 1 torch thread:")
    stock, lean = run("train", False), run("train", True)
    for name, r in (("pfrl stock replay (full stacks)", stock), ("hypcli frame replay", lean)):
        print(f"  {name:34s} {r['steps_per_cpu_s']:7.1f} steps/CPU-s [{r['steps_per_wall_s']:6.1f} "
              f"wall], {r['bytes_per_transition']:8.0f} B/transition, peak RSS {r['peak_rss_mb']:6.0f} MB "
              f"({r['updates']} updates)")
    print(f"  ratio frame/stock: speed {lean['steps_per_cpu_s'] / stock['steps_per_cpu_s']:.2f}x, "
          f"bytes/transition {stock['bytes_per_transition'] / lean['bytes_per_transition']:.1f}x fewer")
    print(f"replay fill only, {FILL} transitions (no network):")
    stock, lean = run("fill", False), run("fill", True)
    for name, r in (("pfrl stock replay (full stacks)", stock), ("hypcli frame replay", lean)):
        print(f"  {name:34s} {r['bytes_per_transition']:8.0f} B/transition, peak RSS "
              f"{r['peak_rss_mb']:6.0f} MB (+{r['rss_growth_mb']:.0f} MB while filling)")
    print(f"  ratio: {stock['bytes_per_transition'] / lean['bytes_per_transition']:.1f}x fewer bytes, "
          f"{stock['rss_growth_mb'] / max(lean['rss_growth_mb'], 1):.1f}x less RSS growth; at the "
          f"paper's 1e5-transition replay: {stock['bytes_per_transition'] * 1e5 / 2**30:.2f} GiB "
          f"against {lean['bytes_per_transition'] * 1e5 / 2**30:.2f} GiB per option")


if __name__ == "__main__":
    if len(sys.argv) == 4 and sys.argv[1] == "--child":
        print(json.dumps(child(sys.argv[2], sys.argv[3] == "1")))
    else:
        main()
