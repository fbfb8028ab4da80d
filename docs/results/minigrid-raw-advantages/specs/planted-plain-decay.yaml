# A variant of the packaged doormultikey-planted: the plain explorer with epsilon from an
# option's first step (stages perfect-plain-decay and planted-plain-decay, PPO's choice), seed 0,
# tasks 4-7. Same cell keys and params as the package's stages.
name: doormultikey-planted
runs: /work/runs/minigrid-planted-bandit
vars:
  steps: 100000
  decoys: mixed
axes:
  selection: [ppo]
  task: [4, 5, 6, 7]
  seed: [0]
stages:
  - name: perfect-plain-decay
    type: run-agent
    over: [seed, task]
    key: "perfect-plain-decay-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false, epsilon_from_reward: false}
  - name: planted-plain-decay
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-plain-decay-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false, epsilon_from_reward: false}
  - name: report
    type: report
