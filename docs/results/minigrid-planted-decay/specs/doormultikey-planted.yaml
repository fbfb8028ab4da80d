# A variant of the packaged doormultikey-planted: epsilon from an option's first step, seed 0,
# tasks 5 and 7; PPO's choice beside perfect (the package's stages perfect-decay and planted-decay).
name: doormultikey-planted
runs: /work/runs/minigrid-planted-bandit
vars:
  steps: 100000
  decoys: mixed
axes:
  selection: [ppo]
  task: [5, 7]
  seed: [0]
stages:
  - name: perfect-decay
    type: run-agent
    over: [seed, task]
    key: "perfect-decay-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {epsilon_from_reward: false}
  - name: planted-decay
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-decay-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {epsilon_from_reward: false}
  - name: report
    type: report
