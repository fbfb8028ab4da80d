# The cost of hypotheses (issue 24): planted ensembles with K = 2, 3, 5 and 10 members per
# subgoal, every decoy of one kind, PPO's choice, beside perfect terminations, which are K = 1:
# a planted ensemble of one member is perfect record for record (tests/agent), so it is not run
# twice. `decoys` is the hardest kind the K=3 runs (doormultikey-planted) found: `shifted` (the
# true predicate one cell off, so its option learns to stop next to the key, door or goal) is the
# OpenRedDoor decoy PPO kept choosing even where reward separated it from the true member (page
# minigrid-raw-advantages). The regime is the one where planted K=3 solved every task it ran
# (that page): the plain explorer (an episode's end worth 0) and epsilon from an option's first
# step, so a member that never fires stops exploring, with PPO's raw advantages (the default).
# Three test tasks, seeds 0 and 1; seeds 100-199 are never touched. The report draws env steps
# to 0.8 against K (k_steps.png).
# Run: hyp sweep doormultikey-planted-k   (--dry-run lists the cells and their cost)
name: doormultikey-planted-k
runs: runs/minigrid-planted-k
vars:
  steps: 100000
  decoys: shifted
axes:
  k: [2, 3, 5, 10]
  task: [4, 6, 9]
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
      dqn: &regime {explorer_seeks_goal: false, epsilon_from_reward: false}
  - name: planted
    type: run-agent
    over: [k, seed, task]
    key: "planted-k{k}-t{task}-s{seed}"
    params:
      method: planted
      planted_k: "{k}"
      decoys: "{decoys}"
      seed: "{seed}"
      task_seed: "{task}"
      steps: "{steps}"
      dqn: *regime
  - name: report
    type: report
