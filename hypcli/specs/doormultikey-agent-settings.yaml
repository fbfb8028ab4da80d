# The measurement behind the agent's defaults (issue "Options that learn"): the perfect-termination
# agent on the paper's test tasks 3-9 (never the held-out seeds 100-199), one setting varied at a time.
# Run: hyp sweep doormultikey-agent-settings   (--set steps=150000 for the issue's budget)
name: doormultikey-agent-settings
runs: runs/agent-settings
vars:
  steps: 60000
axes:
  task: [3, 4, 5, 6, 7, 8, 9]
  timeout: [10, 50]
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
