# A variant of the packaged doormultikey-planted, stage perfect-raw: perfect terminations under
# the default explorer and epsilon decay, PPO's advantages not standardised, on the cells where
# the defaults failed: task 3 and task 5 of seed 0 at 100k env steps (page minigrid-planted:
# 0.000 and 0.041), and, in perfect-raw-50k.yaml, task 4 of seed 1 at the demo's 50k (0.429 in a
# demo run, copied into this runs folder's demo/).
name: doormultikey-planted
runs: /work/runs/minigrid-plain-raw
vars:
  steps: 100000
axes:
  task: [3, 5]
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
