# A variant of the packaged doormultikey-planted: stages perfect-raw-plain and planted-raw-plain
# (the plain explorer with the default epsilon, held at 1 until an option's first reward; PPO's
# advantages raw), seed 0, tasks 3-6 (page minigrid-planted has the same cells with standardised
# advantages). Same cell keys and params as the package's stages.
name: doormultikey-planted
runs: /work/runs/minigrid-plain-raw
vars:
  steps: 100000
  decoys: mixed
axes:
  selection: [ppo]
  task: [3, 4, 5, 6]
  seed: [0]
stages:
  - name: perfect-raw-plain
    type: run-agent
    over: [seed, task]
    key: "perfect-raw-plain-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false}
      ppo: {standardize_advantages: false}
  - name: planted-raw-plain
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-raw-plain-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false}
      ppo: {standardize_advantages: false}
  - name: report
    type: report
