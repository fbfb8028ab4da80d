# A measured lever that was not adopted: the options' epsilon decay started at their 10th reward
# instead of their first (DQNConfig.epsilon_rewards), for the perfect-termination agent on the
# paper's test tasks 3-9 (never the held-out seeds 100-199), 3 seeds, at Figure 5's budget. The
# same cells at the default (epsilon_rewards 1) are `make figure5`'s perfect runs
# (docs/decisions.md).
# Run: hyp sweep doormultikey-epsilon-rewards   (--dry-run gives its cost)
name: doormultikey-epsilon-rewards
runs: runs/epsilon-rewards
vars:
  steps: 100000
  rewards: 10
axes:
  task: [3, 4, 5, 6, 7, 8, 9]
  seed: [0, 1, 2]
stages:
  - name: perfect
    type: run-agent
    over: [seed, task]
    key: "perfect-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {epsilon_rewards: "{rewards}"}
  - name: report
    type: report
