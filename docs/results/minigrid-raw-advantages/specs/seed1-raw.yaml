# A variant of the packaged doormultikey-planted for seed 1: planted-plain-raw (the plain explorer,
# epsilon from step 1, raw advantages) on tasks 4 and 6, and perfect under the defaults with raw
# advantages on task 4 at the demo's 50k env steps (perfect under the defaults there: 0.429 in
# a demo run, copied into this runs folder's demo/). Same cell keys and params as the package's
# stages but for perfect-raw-50k's budget.
name: doormultikey-planted
runs: /work/runs/minigrid-plain-raw
vars:
  steps: 100000
  decoys: mixed
axes:
  selection: [ppo]
  task: [4, 6]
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
  - name: perfect-raw-50k     # perfect, the defaults with raw advantages, at the demo's budget
    type: run-agent
    over: [seed, task]
    axes: {task: [4]}
    key: "perfect-raw-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: 50000
      ppo: {standardize_advantages: false}
  - name: report
    type: report
