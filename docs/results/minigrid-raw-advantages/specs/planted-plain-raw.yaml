# A variant of the packaged doormultikey-planted: the plain explorer with epsilon from an
# option's first step, PPO's advantages standardised (stages perfect-plain-decay and
# planted-plain-decay, copied from the minigrid-planted-decay page's runs) and raw (stages
# perfect-plain-raw and planted-plain-raw), PPO's choice, seed 0, tasks 4-7. Same cell keys and
# params as the package's stages.
name: doormultikey-planted
runs: /work/runs/minigrid-plain-raw
vars:
  steps: 100000
  decoys: mixed
axes:
  selection: [ppo]
  task: [4, 5, 6, 7]
  seed: [0]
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
