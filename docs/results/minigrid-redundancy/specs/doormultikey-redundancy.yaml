# The redundancy control (issue 24): perfect terminations with 3 independent options (policies)
# per subgoal, against perfect with 1. It separates "more policies" from "a better hypothesis":
# with members that all agree, an ensemble is in effect perfect with several policies per
# termination. Compare with standard/divdis in runs/minigrid-tasks (make figure5), whose
# perfect cells are the policies-1 cells here (`--reuse runs/minigrid-tasks`); tile-id torso, as
# there. Tasks 3-9, seeds 0 and 1; seeds 100-199 are never touched.
# Run: hyp sweep doormultikey-redundancy   (--dry-run lists the cells and their cost)
name: doormultikey-redundancy
runs: runs/minigrid-redundancy
vars:
  steps: 100000
axes:
  policies: [1, 3]
  task: [3, 4, 5, 6, 7, 8, 9]
  seed: [0, 1]
stages:
  - name: perfect
    type: run-agent
    over: [policies, seed, task]
    key: "perfect-p{policies}-t{task}-s{seed}"
    params:
      method: perfect
      policies: "{policies}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {torso: tiles}
  - name: report
    type: report
