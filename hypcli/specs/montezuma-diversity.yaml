# The diversity study (Montezuma, ClimbDownLadder): best-member balanced accuracy after the
# first and the last of the authors' seven room steps, 5 seeds, for DivDis across diversity
# weights with the marginal regulariser off and on, D-BAT, and the cnn and standard baselines.
# Scale `study`: the small CNN, 300 gradient steps per cell, the demo's data density.
# Run: hyp sweep montezuma-diversity   (--dry-run lists the cells and their cost)
name: montezuma-diversity
runs: runs/montezuma-diversity
vars:
  scale: study
axes:
  weight: [0, 3.0e-4, 1.0e-2, 1.0e-1, 1, 10]
  marginal: [0, 1]
  dbat_weight: [3.0e-4, 1]
stages:
  - name: baselines
    type: montezuma-classifier
    params: {scale: "{scale}", seeds: [0, 1, 2, 3, 4], methods: [cnn, standard], room_counts: [1, 7]}
  - name: divdis
    type: montezuma-classifier
    over: [weight, marginal]
    key: "w{weight}-m{marginal}"
    params: {scale: "{scale}", seeds: [0, 1, 2, 3, 4], methods: [divdis], room_counts: [1, 7],
             diversity_weight: "{weight}", marginal_weight: "{marginal}"}
  - name: dbat
    type: montezuma-classifier
    over: [dbat_weight]
    key: "w{dbat_weight}"
    params: {scale: "{scale}", seeds: [0, 1, 2, 3, 4], methods: [dbat], room_counts: [1, 7],
             diversity_weight: "{dbat_weight}"}
  - name: study
    type: montezuma-diversity
    params:
      runs: [{ref: baselines, as: folder}, {ref: divdis, as: folder}, {ref: dbat, as: folder}]
  - name: report
    type: report
