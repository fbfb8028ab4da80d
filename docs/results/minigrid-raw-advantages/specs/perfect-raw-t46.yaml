# A variant of the packaged doormultikey-planted, stage perfect-raw: perfect under the default
# explorer and epsilon decay with PPO's advantages not standardised, on tasks 4 and 6 of seed 0,
# which perfect solves with standardised advantages (page minigrid-planted: 0.980 both), to see
# that raw advantages cost nothing where the defaults already work.
name: doormultikey-planted
runs: /work/runs/minigrid-plain-raw
vars:
  steps: 100000
axes:
  task: [4, 6]
  seed: [0]
stages:
  - name: perfect-raw
    type: run-agent
    over: [seed, task]
    key: "perfect-raw-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      ppo: {standardize_advantages: false}
  - name: report
    type: report
