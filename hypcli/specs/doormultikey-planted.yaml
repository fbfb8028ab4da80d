# Reward-guided disambiguation with members whose rightness we control (issue 24): planted
# ensembles, K=3 members per subgoal, one the true predicate and two decoys (kinds dealt out in
# turn: location, other, shifted, never, always; hypcli/options/planted.py). PPO's own choice
# among the 15 options, and the Thompson-sampling member bandit (selection: bandit), beside
# perfect terminations on the same cells. The control: the frontier explorer alone (flat, epsilon
# 1, no update), which with the default goal-seeking explorer solves the tasks by itself, since
# the state an episode ends in keeps untried actions (hypcli/options/exploration.py); an option
# at epsilon 1 (a `never` decoy) inherits it. So perfect and planted run again with the plain
# explorer (explorer_seeks_goal: false), and with the goal-seeking explorer but epsilon decaying
# from an option's first step (epsilon_from_reward: false, pfrl's and the paper's), so that a decoy
# that never fires stops exploring and acts on its own Q-values; there the bandit runs once more
# with its credit discounted by the env steps to the reward (bandit_discount); and with both
# settings together, the plain explorer and epsilon from an option's first step, once more with
# PPO's advantages left unstandardised (ppo: standardize_advantages: false), whose standardised
# zero-reward advantages drift its choice before any reward; perfect with raw advantages under
# the defaults too, and perfect and planted with raw advantages and the plain explorer alone. Tasks 3-9,
# seeds 0 and 1; seeds 100-199 are never touched. The stages that ran before raw advantages became
# the default keep standardised ones (`ppo: *standardised`), so their cells are the pages' runs. The report's Selection rows read the runs' visited.npz and terminations.npz.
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
      ppo: &standardised {standardize_advantages: true}   # as these stages ran: the default before raw advantages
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
      ppo: *standardised
  - name: explorer            # the control: the explorer alone, goal-seeking (the default)
    type: run-agent
    over: [seed, task]
    key: "explorer-t{task}-s{seed}"
    params: &explorer
      method: flat-dqn
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {epsilon_start: 1.0, epsilon_end: 1.0, replay_start_size: "{steps}"}
      ppo: *standardised
  - name: explorer-plain      # the explorer alone, an episode's end worth 0
    type: run-agent
    over: [seed, task]
    key: "explorer-plain-t{task}-s{seed}"
    params:
      <<: *explorer
      dqn: {epsilon_start: 1.0, epsilon_end: 1.0, replay_start_size: "{steps}", explorer_seeks_goal: false}
  - name: perfect-plain
    type: run-agent
    over: [seed, task]
    key: "perfect-plain-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false}
      ppo: *standardised
  - name: planted-plain
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-plain-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false}
      ppo: *standardised
  - name: perfect-decay       # epsilon decays from an option's first step
    type: run-agent
    over: [seed, task]
    key: "perfect-decay-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {epsilon_from_reward: false}
      ppo: *standardised
  - name: planted-decay
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-decay-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {epsilon_from_reward: false}
      ppo: *standardised
  - name: planted-decay-discount  # the bandit, its credit discounted by 0.95 per env step to the reward
    type: run-agent
    over: [seed, task]
    key: "planted-k3-bandit-discount-decay-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: bandit
      bandit_discount: 0.95
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {epsilon_from_reward: false}
      ppo: *standardised
  - name: perfect-plain-decay # both: the plain explorer, and epsilon from an option's first step
    type: run-agent
    over: [seed, task]
    key: "perfect-plain-decay-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false, epsilon_from_reward: false}
      ppo: *standardised
  - name: planted-plain-decay
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-plain-decay-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false, epsilon_from_reward: false}
      ppo: *standardised
  - name: perfect-raw         # the defaults, PPO's advantages not standardised
    type: run-agent
    over: [seed, task]
    key: "perfect-raw-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      ppo: {standardize_advantages: false}
  - name: perfect-raw-plain   # as perfect-plain, PPO's advantages not standardised
    type: run-agent
    over: [seed, task]
    key: "perfect-raw-plain-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false}
      ppo: {standardize_advantages: false}
  - name: planted-raw-plain   # as planted-plain, PPO's advantages not standardised
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-raw-plain-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false}
      ppo: {standardize_advantages: false}
  - name: perfect-plain-raw   # as perfect-plain-decay, PPO's advantages not standardised
    type: run-agent
    over: [seed, task]
    key: "perfect-plain-decay-raw-t{task}-s{seed}"
    params:
      method: perfect
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false, epsilon_from_reward: false}
      ppo: {standardize_advantages: false}
  - name: planted-plain-raw
    type: run-agent
    over: [selection, seed, task]
    key: "planted-k3-{selection}-plain-decay-raw-t{task}-s{seed}"
    params:
      method: planted
      planted_k: 3
      decoys: "{decoys}"
      selection: "{selection}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: {explorer_seeks_goal: false, epsilon_from_reward: false}
      ppo: {standardize_advantages: false}
  - name: figures
    type: plot-minigrid
    params:
      runs: [{ref: perfect, as: folder}, {ref: planted, as: folder}, {ref: explorer, as: folder},
             {ref: explorer-plain, as: folder}, {ref: perfect-plain, as: folder}, {ref: planted-plain, as: folder},
             {ref: perfect-decay, as: folder}, {ref: planted-decay, as: folder},
             {ref: planted-decay-discount, as: folder},
             {ref: perfect-plain-decay, as: folder}, {ref: planted-plain-decay, as: folder},
             {ref: perfect-raw, as: folder}, {ref: perfect-raw-plain, as: folder},
             {ref: planted-raw-plain, as: folder}, {ref: perfect-plain-raw, as: folder},
             {ref: planted-plain-raw, as: folder}]
      subgoal: OpenRedDoor
      method: planted
  - name: report
    type: report
