# A variant of the packaged doormultikey-planted: epsilon from an option's first step, seed 0,
# tasks 4 and 6; PPO's choice, the bandit's old rule and the bandit with its credit discounted
# (0.95 per env step to the reward), beside perfect. Same cell keys and params as the package's
# stages perfect-decay, planted-decay and planted-decay-discount.
name: doormultikey-planted
runs: /work/runs/minigrid-planted-bandit
vars:
  steps: 100000
  decoys: mixed
axes:
  selection: [ppo, bandit]
  task: [4, 6]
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
  - name: planted-decay-discount
    type: run-agent
    over: [seed, task]
    key: "planted-k3-bandit-discount-decay-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: bandit
      bandit_discount: 0.95
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {epsilon_from_reward: false}
  - name: figures
    type: plot-minigrid
    params:
      runs: [{ref: perfect-decay, as: folder}, {ref: planted-decay, as: folder},
             {ref: planted-decay-discount, as: folder}]
      subgoal: OpenRedDoor
      method: planted
  - name: report
    type: report
