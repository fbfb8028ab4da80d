"""The option learner's compute: a 15-option agent on rendered frames against tile-id grids.

speed     CPU-seconds per 1,000 env steps of the hierarchical agent (PPO over 15 ground-truth
          options, 3 per subgoal standing in for a 3-member ensemble, intra-option learning),
          `DQNConfig(torso="frames")` against `torso="tiles"`, interleaved for ROUNDS rounds
          (frames, tiles, frames, ...) so that a change in machine load hits both; medians and
          the per-round ratio range. CPU time, not wall time: the machine is shared.
learning  `perfect` (5 ground-truth options) on task 3 with each torso, same seed: the mean
          reward of the last 20 episodes. The torsos differ only at float rounding, so the
          runs diverge, but they should learn alike.
Run: .venv/bin/python benchmarks/bench_agent_speed.py [--steps N] [--rounds R] [--learn-steps N]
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
from common import machine_line  # noqa: E402

from hypcli.provenance import cpu_model  # noqa: E402

TASK, WARMUP = 3, 500
TORSOS = ("frames", "tiles")


def agent15(torso: str):
    """The 15-option agent of `bench_agent.py`'s agent-15 part, on the given torso."""
    from hypcli.agent.hierarchical import AgentConfig, HierarchicalAgent, Records, make_ppo
    from hypcli.envs.doormultikey import DoorMultiKeyEnv
    from hypcli.envs.predicates import MINIGRID_SUBGOALS
    from hypcli.options import DQNConfig, PredicateTermination
    from hypcli.options.doormultikey import make_options
    from hypcli.options.pfrl_util import import_pfrl

    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=TASK)
    env.reset()
    # epsilon decays from step 0 (not from the first reward), so greedy actions, which run the
    # network, take their share of the steps from the start
    config = AgentConfig(method="perfect", out=Path("unused"),
                         dqn=DQNConfig(replay_start_size=WARMUP, epsilon_from_reward=False, torso=torso))
    agent = HierarchicalAgent(config, env)
    terms = [PredicateTermination(s, env.layout) for s in MINIGRID_SUBGOALS for _ in range(3)]
    agent.options = make_options(terms, config.dqn, env.renderer, config.timeout, config.learning)
    agent.skills = list(agent.options.options)
    agent.controller = make_ppo(config.ppo, 15, env.renderer, env.observation_space.shape)
    agent.records = Records([s.name for s in agent.skills])
    return agent


def cpu_s_per_1k(torso: str, steps: int) -> float:
    agent = agent15(torso)
    agent.train(WARMUP, show_progress=False)
    cpu = time.process_time()
    agent.train(WARMUP + steps, show_progress=False)
    return (time.process_time() - cpu) / steps * 1000


def final_reward(torso: str, steps: int) -> tuple[float, int]:
    from hypcli.agent.hierarchical import AgentConfig, HierarchicalAgent
    from hypcli.envs.doormultikey import DoorMultiKeyEnv
    from hypcli.options import DQNConfig
    from hypcli.options.pfrl_util import import_pfrl

    import_pfrl().utils.set_random_seed(0)
    agent = HierarchicalAgent(AgentConfig(method="perfect", out=Path("unused"), dqn=DQNConfig(torso=torso)),
                              DoorMultiKeyEnv(task_seed=TASK))
    agent.train(steps, show_progress=False)
    episodes = agent.records.episodes
    return float(np.mean([e[1] for e in episodes[-20:]])), len(episodes)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--steps", type=int, default=2000, help="timed env steps per round and torso")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--learn-steps", type=int, default=0, help="perfect on task 3 per torso (0: skip)")
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(machine_line())
    print(f"cpu: {cpu_model()}, torch threads {torch.get_num_threads()}")
    times: dict[str, list[float]] = {t: [] for t in TORSOS}
    for round_ in range(args.rounds):
        for torso in TORSOS:
            times[torso].append(cpu_s_per_1k(torso, args.steps))
        print(f"round {round_}: " + ", ".join(f"{t} {times[t][-1]:.2f}" for t in TORSOS) + " CPU-s / 1k steps")
    ratios = [f / t for f, t in zip(times["frames"], times["tiles"])]
    print(f"agent-15 ({args.steps} steps after {WARMUP}, {args.rounds} rounds, medians): "
          f"frames {statistics.median(times['frames']):.2f}, tiles {statistics.median(times['tiles']):.2f} "
          f"CPU-s / 1k steps; frames/tiles {statistics.median(ratios):.2f}x "
          f"(rounds {min(ratios):.2f}-{max(ratios):.2f})")
    if args.learn_steps:
        for torso in TORSOS:
            reward, episodes = final_reward(torso, args.learn_steps)
            print(f"perfect task {TASK}, {args.learn_steps} steps, torso {torso}: "
                  f"mean reward of the last 20 of {episodes} episodes {reward:.3f}")


if __name__ == "__main__":
    main()
