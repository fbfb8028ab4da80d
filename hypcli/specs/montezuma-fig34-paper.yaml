# Montezuma Figures 3 and 4 at the paper's scale (with Figure 2's classifiers, reused when montezuma-fig2-paper ran): 300k DQN steps per option, every ladder and room count.
# Run: hyp sweep montezuma-fig34-paper   (--dry-run lists the cells and their cost)
# One folder per seed, so seeds run in parallel; the report pools them.
name: montezuma-fig34-paper
runs: runs/montezuma-paper
vars:
  scale: paper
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
    axes: {seed: [0, 1, 2, 3, 4]}
    key: "s{seed}"
    params: {scale: "{scale}", seeds: ["{seed}"], classifiers: {ref: classifiers}}
  - name: report
    type: report
