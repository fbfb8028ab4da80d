# Montezuma Figure 2 at the paper's scale: 5 seeds, the Nature CNN, the full collection.
# Run: hyp sweep montezuma-fig2-paper   (--dry-run lists the cells and their cost)
# One folder per seed, so seeds run in parallel; the report pools them.
name: montezuma-fig2-paper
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
  - name: report
    type: report
