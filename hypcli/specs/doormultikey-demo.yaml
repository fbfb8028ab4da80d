# DoorMultiKey at demo scale: 4 seeds, two on each of the test tasks 4 and 6, the `minigrid-cells`
# classifier preset (pooled over grid cells; the small-CNN `minigrid-demo` is still runnable with
# --set preset=minigrid-demo).
# Run: hyp sweep doormultikey-demo   (hyp sweep doormultikey-demo --dry-run lists the cells and their cost)
# Options are not pretrained: they learn inside the agent, so every method gets the same
# env-step budget, {steps}. Agent settings other than method, seed, task and steps are
# AgentConfig's defaults. Seed s runs on test task 4 + 2 (s mod 2): tasks whose outcome at this
# budget does not hang on the CPU's float rounding (README, "What `make demo` should show").
name: doormultikey-demo
runs: runs/minigrid-demo
vars:
  steps: 60000              # env steps per agent run, every method
  preset: minigrid-cells    # classifier preset (hypcli/presets/): the one that transfers
axes:
  seed: [0, 1, 2, 3]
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
    over: [method, seed]
    key: "{method}-t{4 + 2 * (seed % 2)}-s{seed}"
    params:
      method: "{method}"
      seed: "{seed}"
      task_seed: "{4 + 2 * (seed % 2)}"
      steps: "{steps}"
      classifiers: {ref: classifiers, optional: true}   # none for perfect and the flat baselines
  - name: figures             # Figures 5 and 6
    type: plot-minigrid
    params:
      runs: {ref: agent, as: folder}
  - name: report
    type: report
