# A variant of the packaged doormultikey-planted: stage perfect-plain-raw (the plain explorer,
# epsilon from step 1, raw advantages), seed 1, tasks 4 and 6 (planted-plain-raw's are in
# seed1-raw.yaml). Same cell keys and params as the package's stage.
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
