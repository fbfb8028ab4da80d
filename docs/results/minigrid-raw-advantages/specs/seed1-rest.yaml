# A variant of the packaged doormultikey-planted: stages perfect-plain-raw and planted-plain-raw
# (the plain explorer, epsilon from step 1, raw advantages) for seed 1 on tasks 3, 5, 7, 8, 9,
# which completes planted K=3 against perfect over tasks 3-9 x seeds 0, 1 in this regime.
# Same cell keys and params as the package's stages.
name: doormultikey-planted
runs: /work/runs/minigrid-plain-raw
vars:
  steps: 100000
  decoys: mixed
axes:
  selection: [ppo]
  task: [3, 5, 7, 8, 9]
  seed: [1]
stages:
  - name: planted-plain-raw
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-plain-decay-raw-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false, epsilon_from_reward: false}
      ppo: {standardize_advantages: false}
  - name: perfect-plain-raw
    type: run-agent
    over: [seed, task]
    key: "perfect-plain-decay-raw-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false, epsilon_from_reward: false}
      ppo: {standardize_advantages: false}
  - name: report
    type: report
