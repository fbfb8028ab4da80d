# Montezuma Figures 3 and 4 at the study scale (with Figure 2's classifiers, reused when
# montezuma-fig2-study ran): 5,000 DQN steps per option, 20 executions, ladders 0, 5 and 11,
# room counts 1, 4 and 7, 5 seeds.
# Run: hyp sweep montezuma-fig34-study   (--dry-run lists the cells and their cost)
# One folder per seed, so seeds run in parallel; the report pools them.
name: montezuma-fig34-study
runs: runs/montezuma-study
vars:
  scale: study
axes:
  seed: [0, 1, 2, 3, 4]
stages:
  - name: classifiers         # Figure 2: ladder rooms added in the authors' seven steps
    type: montezuma-classifier
    over: [seed]
    key: "s{seed}"
    params: {scale: "{scale}", seeds: ["{seed}"]}
  - name: policy              # Figures 3 and 4: an option per ladder top and best member
    type: montezuma-policy
    over: [seed]
    key: "s{seed}"
    params: {scale: "{scale}", seeds: ["{seed}"], classifiers: {ref: classifiers}}
  - name: report
    type: report
