# The measurement behind the agent's defaults: the perfect-termination agent (ground-truth
# options learning inside the agent, intra-option learning, choice masking) on the paper's test
# tasks 3-9, never the held-out seeds 100-199, at option timeouts 10 (the authors') and 50;
# and the flat baselines at the same budget and episode limit. One seed per cell.
# Run: hyp sweep doormultikey-agent-settings   (--set steps=150000 for the issue's budget)
name: doormultikey-agent-settings
runs: runs/agent-settings
vars:
  steps: 60000
axes:
  task: [3, 4, 5, 6, 7, 8, 9]
  timeout: [10, 50]
  method: [flat-dqn, flat-ppo]
stages:
  - name: agent
    type: run-agent
    over: [timeout, task]
    key: "perfect-T{timeout}-t{task}-s0"
    params:
      method: perfect
      seed: 0
      task_seed: "{task}"
      steps: "{steps}"
      timeout: "{timeout}"
  - name: flat                # the flat baselines at the same budget and episode limit
    type: run-agent
    over: [method, task]
    axes: {method: [flat-dqn, flat-ppo]}
    key: "{method}-t{task}-s0"
    params:
      method: "{method}"
      seed: 0
      task_seed: "{task}"
      steps: "{steps}"
  - name: report
    type: report
