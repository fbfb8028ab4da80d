# Figure 5 in the paper's regime (issue 24): the authors' classifier network (`minigrid`
# preset, a head that reads every cell at a fixed position), whose members differ from task to
# task, so that the controller has something to select. All six methods, plus divdis with
# diversity 1 and marginal 1 (the setting where members differed most), tasks 3-9, seeds 0 and
# 1, 100k env steps per run, episode limit 640. Seeds 100-199 are never touched. The report's
# Selection row scores every learned ensemble's choices by its members' balanced accuracy on
# the visited states, and the single-CNN row says what produced any gap. Option agents and the
# flat DQN read tile ids (`dqn: {torso: tiles}`), as in doormultikey-tasks, whose perfect and flat cells
# these are (`hyp sweep ... --reuse runs/minigrid-tasks`).
# Run: hyp sweep doormultikey-paper-regime   (--dry-run lists the cells and their cost)
name: doormultikey-paper-regime
runs: runs/minigrid-paper-regime
vars:
  steps: 100000
  preset: minigrid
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
  - name: classifiers-dm      # divdis, diversity 1 + marginal 1
    type: train-classifiers
    over: [seed]
    key: "divdis-d1-m1-s{seed}"
    params:
      labeled: {ref: labeled}
      unlabeled: {ref: unlabeled}
      method: divdis
      seed: "{seed}"
      preset: "{preset}"
      diversity_weight: 1.0
      marginal_weight: 1.0
  - name: eval                # member accuracies per test task
    type: eval-classifiers
    over: [method, seed]
    axes: {method: [cnn, standard, divdis]}
    key: "{method}-s{seed}"
    params:
      run: {ref: classifiers}
      data: [{ref: test}]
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
  - name: agent-dm            # divdis at diversity 1 + marginal 1
    type: run-agent
    over: [seed, task]
    key: "divdis-d1-m1-t{task}-s{seed}"
    params:
      method: divdis
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      classifiers: {ref: classifiers-dm}
      dqn: {torso: tiles}
  - name: figures             # Figure 5, Figure 6 for the door and its selection panel
    type: plot-minigrid
    params:
      runs: [{ref: perfect, as: folder}, {ref: flat, as: folder}, {ref: flat-ppo, as: folder}, {ref: agent, as: folder}]
      subgoal: OpenRedDoor
  - name: report
    type: report
