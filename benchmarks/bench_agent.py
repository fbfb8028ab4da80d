"""Agent speed and memory: hypcli's pfrl agents against Stable-Baselines3's DQN, side by side.

Parts, each in its own process so that peak RSS is its own:
  sb3-dqn    SB3 DQN on DoorMultiKey (frames in its replay), the same GridTorso network
             (SB3 divides pixels by 255 itself), replay 1e5, batch 32, train every 4 steps
  flat-dqn   hypcli's pfrl DQN (prioritized replay of compact states, fused Adam)
  agent-15   the whole hierarchical agent learning: PPO over 15 DQN options (3 ground-truth
             hypotheses per subgoal standing in for a 3-member ensemble), intra-option
             learning (one shared replay and network, every option learns from every step)
  agent-15-separate  the same with one DQN per option, each learning from its own steps
  replay-15  15 option replays filled to the paper's 1e5 transitions each: peak RSS
  replay-shared  the intra-option learner's single replay for all 15 options at 1e5: peak RSS
Rates are env steps per CPU second of the process (the machine is shared, so CPU time is
the steadier figure); wall-clock rates in brackets. The three rate parts run interleaved for
ROUNDS rounds (sb3, flat, agent, sb3, ...), so a change in machine load hits all of them;
the figures are medians over rounds, and the ratio range shows the spread.
Run: .venv/bin/python benchmarks/bench_agent.py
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

STEPS, WARMUP, REPLAY, TASK, ROUNDS = 3000, 500, 100_000, 3, 3
# Epsilon decays linearly from step 0 over 8,000 steps in every part, SB3's schedule, so each
# takes the same share of greedy actions (a random action skips the Q-network). The agent's
# default holds epsilon at 1 until an option's first reward, which would flatter its rate.
SAME_EPSILON = {"epsilon_from_reward": False}


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def timed(loop) -> dict[str, float]:
    wall, cpu = time.perf_counter(), time.process_time()
    loop()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    return {"steps_per_cpu_s": STEPS / cpu, "steps_per_wall_s": STEPS / wall}


def part_sb3() -> dict[str, float]:
    import gymnasium as gym
    from stable_baselines3 import DQN
    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    from hypcli.envs.doormultikey import DoorMultiKeyEnv
    from hypcli.options.networks import GridTorso, grid_of

    env = DoorMultiKeyEnv(task_seed=TASK)

    class Torso(BaseFeaturesExtractor):
        def __init__(self, space: gym.spaces.Box) -> None:
            super().__init__(space, features_dim=128)
            self.torso = GridTorso(space.shape[0], 128, scale=1.0, grid=grid_of(env.renderer))  # SB3 already scales to [0, 1]

        def forward(self, x: torch.Tensor) -> torch.Tensor:
            return self.torso(x)

    model = DQN("CnnPolicy", env, buffer_size=REPLAY, learning_starts=WARMUP, batch_size=32,
                train_freq=4, target_update_interval=8, learning_rate=2.5e-4, gamma=0.9,
                exploration_fraction=8000 / (WARMUP + STEPS), exploration_final_eps=0.01,
                policy_kwargs={"features_extractor_class": Torso, "net_arch": [],
                               "optimizer_kwargs": {"fused": True}}, seed=0, device="cpu")
    model.learn(WARMUP)
    result = timed(lambda: model.learn(STEPS, reset_num_timesteps=False))
    return result | {"peak_rss_mb": peak_rss_mb()}


def part_flat_dqn() -> dict[str, float]:
    from hypcli.agent.hierarchical import AgentConfig, HierarchicalAgent
    from hypcli.envs.doormultikey import DoorMultiKeyEnv
    from hypcli.options import DQNConfig
    from hypcli.options.pfrl_util import import_pfrl

    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=TASK)
    agent = HierarchicalAgent(AgentConfig(method="flat-dqn", out=Path("unused"),
                                          dqn=DQNConfig(replay_start_size=WARMUP, replay_size=REPLAY, **SAME_EPSILON)), env)
    agent.train(WARMUP, show_progress=False)
    result = timed(lambda: agent.train(WARMUP + STEPS, show_progress=False))
    return result | {"peak_rss_mb": peak_rss_mb()}


def part_agent15(learning: str = "intra") -> dict[str, float]:
    from hypcli.agent.hierarchical import AgentConfig, HierarchicalAgent, Records
    from hypcli.envs.doormultikey import DoorMultiKeyEnv
    from hypcli.envs.predicates import MINIGRID_SUBGOALS
    from hypcli.options import DQNConfig, PredicateTermination
    from hypcli.options.pfrl_util import import_pfrl
    from hypcli.options.doormultikey import make_options

    import_pfrl().utils.set_random_seed(0)
    env = DoorMultiKeyEnv(task_seed=TASK)
    env.reset()
    start = WARMUP if learning == "intra" else WARMUP // 15  # one shared replay, or one per option
    config = AgentConfig(method="perfect", out=Path("unused"), learning=learning,
                         dqn=DQNConfig(replay_start_size=start, replay_size=REPLAY, **SAME_EPSILON))
    agent = HierarchicalAgent(config, env)
    terms = [PredicateTermination(s, env.layout) for s in MINIGRID_SUBGOALS for _ in range(3)]
    agent.options = make_options(terms, config.dqn, env.renderer, config.timeout, learning)
    agent.skills = list(agent.options.options)
    from hypcli.agent.hierarchical import make_ppo
    agent.controller = make_ppo(config.ppo, 15, env.renderer, env.observation_space.shape)
    agent.records = Records([s.name for s in agent.skills])
    agent.train(WARMUP, show_progress=False)
    result = timed(lambda: agent.train(WARMUP + STEPS, show_progress=False))
    return result | {"peak_rss_mb": peak_rss_mb()}


def part_replay15() -> dict[str, float]:
    """Fill 15 option replays (pfrl PrioritizedReplayBuffers) with 1e5 compact transitions each.

    Transitions come from a pool of real random-walk transitions; each stored state is its
    own array, as in a live run, so the figure includes numpy's per-object overhead.
    """
    from hypcli.envs.doormultikey import DoorMultiKeyEnv
    from hypcli.options.priority_tree import prioritized_replay

    env = DoorMultiKeyEnv(task_seed=TASK)
    env.reset()
    rng = np.random.default_rng(0)
    pool = []
    state = env.get_state()
    for _ in range(20_000):
        action = int(rng.integers(7))
        _, reward, terminated, truncated, _ = env.step(action)
        pool.append((state, action, float(reward), env.get_state(), bool(terminated)))
        state = env.get_state()
        if terminated or truncated:
            env.reset()
            state = env.get_state()
    wall = time.perf_counter()
    replays = []
    for _ in range(15):
        replay = prioritized_replay(REPLAY)
        for i in range(REPLAY):
            s, a, r, nxt, term = pool[i % len(pool)]
            replay.append(state=s.copy(), action=a, reward=r, next_state=nxt.copy(),
                          next_action=None, is_state_terminal=term)
        replays.append(replay)
    return {"transitions": sum(len(r) for r in replays), "fill_s": time.perf_counter() - wall,
            "peak_rss_mb": peak_rss_mb()}


def part_replay_shared() -> dict[str, float]:
    """The intra-option learner's one replay for all 15 options, filled to 1e5 transitions of
    real agent steps (two compact states, the action, two bits per option)."""
    from hypcli.envs.doormultikey import DoorMultiKeyEnv
    from hypcli.envs.predicates import MINIGRID_SUBGOALS
    from hypcli.options import DQNConfig, OptionSet, PredicateTermination
    from hypcli.options.frames import GridFrames

    env = DoorMultiKeyEnv(task_seed=TASK)
    env.reset()
    terms = [PredicateTermination(s, env.layout) for s in MINIGRID_SUBGOALS for _ in range(3)]
    options = OptionSet(terms, DQNConfig(replay_start_size=REPLAY + 1, replay_size=REPLAY), 7, GridFrames(env.renderer), 50)
    wall = time.perf_counter()
    while len(options.learner.replay) < REPLAY:
        env.reset()
        options.execute(len(options.learner.replay) % 15, env, env.get_state(), learn=True)
    return {"transitions": len(options.learner.replay), "fill_s": time.perf_counter() - wall,
            "peak_rss_mb": peak_rss_mb()}


PARTS = {"sb3-dqn": part_sb3, "flat-dqn": part_flat_dqn, "agent-15": part_agent15,
         "agent-15-separate": lambda: part_agent15("separate"), "replay-15": part_replay15,
         "replay-shared": part_replay_shared}


def run_part(name: str) -> dict[str, float]:
    """One part in a fresh process, so its peak RSS is its own."""
    proc = subprocess.run([sys.executable, __file__, "--part", name], capture_output=True, text=True)
    if proc.returncode != 0:
        raise SystemExit(f"{name} failed:\n{proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    if len(sys.argv) == 3 and sys.argv[1] == "--part":
        torch.set_num_threads(1)
        print(json.dumps(PARTS[sys.argv[2]]()))
        return
    torch.set_num_threads(1)
    print(machine_line())
    print(f"DoorMultiKey task {TASK}, {STEPS} timed env steps after {WARMUP} warm-up steps, replay {REPLAY}, "
          "torch threads 1 in every part")
    rated = ("sb3-dqn", "flat-dqn", "agent-15", "agent-15-separate")
    rounds = [{name: run_part(name) for name in rated} for _ in range(ROUNDS)]
    results = {name: {key: float(np.median([r[name][key] for r in rounds])) for key in rounds[0][name]}
               for name in rated}
    results["replay-15"] = run_part("replay-15")
    results["replay-shared"] = run_part("replay-shared")
    base = results["sb3-dqn"]["steps_per_cpu_s"]
    print(f"medians over {ROUNDS} interleaved rounds")
    for name in rated:
        r = results[name]
        ratios = [x[name]["steps_per_cpu_s"] / x["sb3-dqn"]["steps_per_cpu_s"] for x in rounds]
        print(f"{name:>17}: {r['steps_per_cpu_s']:7.0f} steps/cpu-s ({r['steps_per_wall_s']:.0f}/wall-s)  "
              f"{r['steps_per_cpu_s'] / base:5.2f}x sb3-dqn (rounds {min(ratios):.2f}-{max(ratios):.2f}x)  "
              f"peak RSS {r['peak_rss_mb']:.0f} MB")
    r = results["replay-15"]
    naive_gb = r["transitions"] * 2 * 3 * 84 * 84 / 1e9
    print(f"replay-15: 15 x {REPLAY} transitions of compact states, peak RSS {r['peak_rss_mb']:.0f} MB "
          f"(two uint8 frames per transition would be {naive_gb:.0f} GB), filled in {r['fill_s']:.0f} s")
    r = results["replay-shared"]
    print(f"replay-shared: the intra-option learner's one replay for 15 options, {r['transitions']} transitions, "
          f"peak RSS {r['peak_rss_mb']:.0f} MB")


if __name__ == "__main__":
    main()
