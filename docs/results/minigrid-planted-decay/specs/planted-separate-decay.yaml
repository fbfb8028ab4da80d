# A variant of the packaged doormultikey-planted: options that learn from their own executions
# only (learning: separate, the authors' code's), with epsilon from an option's first step, seed 0,
# tasks 4 and 6, perfect and planted K=3 (PPO's choice). Intra-option learning (the default) lets
# GoToGoal's option learn from every step, and so the whole task.
name: doormultikey-planted
runs: /work/runs/minigrid-planted-bandit
vars:
  steps: 100000
  decoys: mixed
axes:
  selection: [ppo]
  task: [4, 6]
  seed: [0]
stages:
  - name: perfect-separate-decay
    type: run-agent
    over: [seed, task]
    key: "perfect-separate-decay-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      learning: separate
      dqn: {epsilon_from_reward: false}
  - name: planted-separate-decay
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-separate-decay-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      learning: separate
      dqn: {epsilon_from_reward: false}
  - name: report
    type: report
