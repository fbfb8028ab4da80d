# Montezuma Figure 2 at demo scale: 3 seeds, the small CNN, a sparse collection.
# Run: hyp sweep montezuma-fig2-demo   (--dry-run lists the cells and their cost)
# One folder per seed, so seeds run in parallel; the report pools them.
name: montezuma-fig2-demo
runs: runs/montezuma-demo
vars:
  scale: demo
axes:
  seed: [0, 1, 2]
stages:
  - name: classifiers         # Figure 2: ladder rooms added in the authors' seven steps
    type: montezuma-classifier
    over: [seed]
    key: "s{seed}"
    params: {scale: "{scale}", seeds: ["{seed}"]}
  - name: report
    type: report
