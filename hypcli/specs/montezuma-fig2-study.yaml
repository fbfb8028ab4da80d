# Montezuma Figure 2 at the diversity study's scale: 5 seeds, the small CNN, 300 gradient steps
# per cell, the demo's data density, every one of the authors' seven room steps.
# Run: hyp sweep montezuma-fig2-study   (--dry-run lists the cells and their cost)
# One folder per seed, so seeds run in parallel; the report pools them.
name: montezuma-fig2-study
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
  - name: report
    type: report
