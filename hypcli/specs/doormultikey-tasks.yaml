# Figure 5 over the paper's test tasks 3-9: all six methods, 2 seeds, every task, at the budget
# of the perfect-termination target (100k env steps per run, every method, episode limit 640).
# Classifiers use the `minigrid-cells` preset, the one that transfers (docs/decisions.md).
# Option agents and the flat DQN read tile ids (`dqn: {torso: tiles}`): the same network up
# to float rounding at about 1.4x fewer CPU-seconds (docs/decisions.md).
# Seeds 100-199 are never touched here.
# Run: make figure5   (or hyp sweep doormultikey-tasks; --dry-run lists the cells and their cost)
# A killed or stopped sweep started again skips every finished cell and
# resumes killed agent runs from their last checkpoint. Cells run in the order listed below,
# so the perfect (3 seeds) and flat baselines finish first.
name: doormultikey-tasks
runs: runs/minigrid-tasks
vars:
  steps: 100000
  preset: minigrid-cells
axes:
  method: [perfect, flat-dqn, flat-ppo, cnn, standard, divdis]   # each stage takes its part
  task: [3, 4, 5, 6, 7, 8, 9]
  seed: [0, 1]
stages:
  - name: labeled             # task 0, labeled
    type: collect-minigrid
    params: {seeds: [0]}
  - name: unlabeled           # tasks 1 and 2, for divdis (labels never read)
    type: collect-minigrid
    params: {seeds: [1, 2], unlabeled: true}
  - name: test                # the test tasks 3-9, for evaluation only
    type: collect-minigrid
    params: {seeds: [3, 4, 5, 6, 7, 8, 9], unlabeled: true}
  - name: classifiers
    type: train-classifiers
    over: [method, seed]
    axes: {method: [cnn, standard, divdis]}
    key: "{method}-s{seed}"
    params:
      labeled: {ref: labeled}
      unlabeled: {ref: unlabeled}
      method: "{method}"
      seed: "{seed}"
      preset: "{preset}"
  - name: eval                # member accuracies per test task
    type: eval-classifiers
    over: [method, seed]
    axes: {method: [cnn, standard, divdis]}
    key: "{method}-s{seed}"
    params:
      run: {ref: classifiers}
      data: [{ref: test}]
  - name: perfect-seed2       # a third seed of the perfect baseline, for its 3-seed target (not in Figure 5)
    type: run-agent
    over: [task]
    key: "perfect-t{task}-s2"
    params:
      method: perfect
      seed: 2
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {torso: tiles}
  - name: perfect             # the perfect baseline
    type: run-agent
    over: [seed, task]
    key: "perfect-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {torso: tiles}
  - name: flat                # the flat baselines: DQN over primitive actions, on tile ids too
    type: run-agent
    over: [seed, task]
    key: "flat-dqn-t{task}-s{seed}"
    params:
      method: flat-dqn
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {torso: tiles}
  - name: flat-ppo            # and PPO over primitive actions (it has no DQN)
    type: run-agent
    over: [seed, task]
    key: "flat-ppo-t{task}-s{seed}"
    params:
      method: flat-ppo
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
  - name: agent               # the hierarchical agent over each method's hypotheses
    type: run-agent
    over: [seed, method, task]
    axes: {method: [cnn, standard, divdis]}
    key: "{method}-t{task}-s{seed}"
    params:
      method: "{method}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      classifiers: {ref: classifiers}
      dqn: {torso: tiles}
  - name: figures             # Figure 5, and Figure 6 for the door
    type: plot-minigrid
    params:
      runs: [{ref: perfect, as: folder}, {ref: flat, as: folder}, {ref: flat-ppo, as: folder}, {ref: agent, as: folder}]
      subgoal: OpenRedDoor
  - name: figures-goal        # Figure 6 for the goal
    type: plot-minigrid
    params:
      runs: [{ref: perfect, as: folder}, {ref: flat, as: folder}, {ref: flat-ppo, as: folder}, {ref: agent, as: folder}]
      subgoal: GoToGoal
  - name: report
    type: report
