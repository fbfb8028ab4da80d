# Montezuma Figures 3 and 4 at demo scale (with Figure 2's classifiers, reused when montezuma-fig2-demo ran): options for seeds 0 and 1.
# Run: hyp sweep montezuma-fig34-demo   (--dry-run lists the cells and their cost)
# One folder per seed, so seeds run in parallel; the report pools them.
name: montezuma-fig34-demo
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
  - name: policy              # Figures 3 and 4: an option per ladder top and best member
    type: montezuma-policy
    over: [seed]
    axes: {seed: [0, 1]}
    key: "s{seed}"
    params: {scale: "{scale}", seeds: ["{seed}"], classifiers: {ref: classifiers}}
  - name: report
    type: report
