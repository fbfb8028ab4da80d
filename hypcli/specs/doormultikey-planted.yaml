# Reward-guided disambiguation with members whose rightness we control (issue 24): planted
# ensembles, K=3 members per subgoal, one the true predicate and two decoys (kinds dealt out in
# turn: location, other, shifted, never, always; hypcli/options/planted.py). PPO's own choice
# among the 15 options, and the Thompson-sampling member bandit (selection: bandit), beside
# perfect terminations on the same cells, and the redundancy control: perfect with 3 policies per
# termination, as many options as planted K=3 has (15), so that "more options" and "the right
# member" can be told apart. Tasks 3-9, seeds 0 and 1; seeds 100-199 are never touched. The
# report's Selection rows read the runs' visited.npz and terminations.npz.
# Run: hyp sweep doormultikey-planted   (--dry-run lists the cells and their cost)
name: doormultikey-planted
runs: runs/minigrid-planted
vars:
  steps: 100000
  decoys: mixed
axes:
  selection: [ppo, bandit]
  task: [3, 4, 5, 6, 7, 8, 9]
  seed: [0, 1]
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
  - name: redundancy          # perfect terminations, 3 independent policies each: 15 options
    type: run-agent
    over: [seed, task]
    key: "perfect-p3-t{task}-s{seed}"
    params:
      method: perfect
      policies: 3
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
  - name: planted
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
  - name: figures
    type: plot-minigrid
    params:
      runs: [{ref: perfect, as: folder}, {ref: redundancy, as: folder}, {ref: planted, as: folder}]
      subgoal: OpenRedDoor
      method: planted
  - name: report
    type: report
