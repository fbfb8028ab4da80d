# The whole DoorMultiKey pipeline in about a minute, to test results pages on a real runs folder
# (tests/test_docs.py). Its numbers say nothing about the method: 400 env steps learn nothing.
name: pages-tiny
runs: runs/pages-tiny
vars: {steps: 400}
axes:
  seed: [0, 1]
  method: [perfect, cnn, flat-dqn]
stages:
  - name: labeled
    type: collect-minigrid
    params: {seeds: [0], random_placements: 20}
  - name: test
    type: collect-minigrid
    params: {seeds: [3, 4], unlabeled: true, random_placements: 20}
  - name: classifiers
    type: train-classifiers
    over: [method, seed]
    axes: {method: [cnn]}
    key: "cnn-s{seed}"
    params: {labeled: {ref: labeled}, method: cnn, seed: "{seed}", preset: minigrid-demo, epochs: 1}
  - name: eval
    type: eval-classifiers
    over: [method, seed]
    axes: {method: [cnn]}
    key: "cnn-s{seed}"
    params: {run: {ref: classifiers}, data: [{ref: test}]}
  - name: agent
    type: run-agent
    over: [method, seed]
    key: "{method}-t{3 + seed}-s{seed}"
    params:
      method: "{method}"
      seed: "{seed}"
      task_seed: "{3 + seed}"
      steps: "{steps}"
      max_episode_steps: 40
      classifiers: {ref: classifiers, optional: true}
  - name: report
    type: report
