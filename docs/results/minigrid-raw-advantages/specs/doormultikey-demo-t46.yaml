# DoorMultiKey at demo scale: the `minigrid-cells` classifier preset (pooled over grid cells;
# the small-CNN `minigrid-demo` is still runnable with --set preset=minigrid-demo), six agents on
# held-out tasks 4 and 6, two seeds each. Those two tasks were chosen because perfect
# terminations solve them in every setting and seed measured (pages minigrid-planted and
# minigrid-planted-decay), so the demo's outcome does not hang on which way one run falls; task
# 3, which perfect fails in every setting measured, is left to `doormultikey-tasks`.
# Run: hyp sweep doormultikey-demo   (hyp sweep doormultikey-demo --dry-run lists the cells and their cost)
# Options are not pretrained: they learn inside the agent, so every method gets the same
# env-step budget, {steps}. Agent settings other than method, seed, task and steps are
# AgentConfig's defaults. Classifier seed s serves the agents of seed s on both tasks.
name: doormultikey-demo
runs: runs/minigrid-demo
vars:
  steps: 50000              # env steps per agent run, every method
  preset: minigrid-cells    # classifier preset (hypcli/presets/): the one that transfers
axes:
  seed: [0, 1]
  task: [4, 6]
  method: [perfect, cnn, standard, divdis, flat-dqn, flat-ppo]
stages:
  - name: labeled             # task 0, labeled
    type: collect-minigrid
    params: {seeds: [0]}
  - name: unlabeled           # tasks 1 and 2, for divdis (labels never read)
    type: collect-minigrid
    params: {seeds: [1, 2], unlabeled: true}
  - name: test                # held-out tasks 3-9, for evaluation only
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
  - name: eval                # member accuracies on the held-out tasks
    type: eval-classifiers
    over: [method, seed]
    axes: {method: [cnn, standard, divdis]}
    key: "{method}-s{seed}"
    params:
      run: {ref: classifiers}
      data: [{ref: test}]
  - name: agent
    type: run-agent
    over: [method, task, seed]
    key: "{method}-t{task}-s{seed}"
    params:
      method: "{method}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      classifiers: {ref: classifiers, optional: true}   # none for perfect and the flat baselines
  - name: figures             # Figures 5 and 6
    type: plot-minigrid
    params:
      runs: {ref: agent, as: folder}
  - name: report
    type: report
