# The diversity study (Montezuma, ClimbDownLadder): best-member balanced accuracy after the
# first and the last of the authors' seven room steps, 5 seeds, for DivDis across diversity
# weights with the marginal regulariser off and on, D-BAT, and the cnn and standard baselines.
# Scale `study`: the small CNN, 300 gradient steps per cell, the demo's data density.
# The datasets (and the fresh confirm set) are collected once; every classifier shares them.
# Run: hyp sweep montezuma-diversity   (--dry-run lists the cells and their cost)
name: montezuma-diversity
runs: runs/montezuma-diversity
vars:
  scale: study
axes:
  weight: [0, 3.0e-4, 1.0e-2, 1.0e-1, 1, 10]
  marginal: [0, 1]
  dbat_weight: [3.0e-4, 1]
  seed: [0, 1, 2, 3, 4]
  n_rooms: [1, 7]
  method: [cnn, standard]
stages:
  - name: data                # the datasets, collected once and shared by every cell
    type: collect-montezuma
    over: [dataset]
    axes: {dataset: [train, eval, unlabeled, confirm]}
    key: "{dataset}"
    params: {scale: "{scale}", dataset: "{dataset}"}
  - name: baselines
    type: montezuma-classifier
    over: [n_rooms, seed, method]
    key: "n{n_rooms}-{method}-s{seed}"
    params: {scale: "{scale}", method: "{method}", seed: "{seed}", n_rooms: "{n_rooms}",
             train: {ref: data, where: {dataset: train}},
             eval: {ref: data, where: {dataset: eval}},
             unlabeled: {ref: data, where: {dataset: unlabeled}}}
  - name: divdis
    type: montezuma-classifier
    over: [weight, marginal, n_rooms, seed]
    key: "w{weight}-m{marginal}-n{n_rooms}-s{seed}"
    params: {scale: "{scale}", method: divdis, seed: "{seed}", n_rooms: "{n_rooms}",
             diversity_weight: "{weight}", marginal_weight: "{marginal}",
             train: {ref: data, where: {dataset: train}},
             eval: {ref: data, where: {dataset: eval}},
             unlabeled: {ref: data, where: {dataset: unlabeled}}}
  - name: dbat
    type: montezuma-classifier
    over: [dbat_weight, n_rooms, seed]
    key: "w{dbat_weight}-n{n_rooms}-s{seed}"
    params: {scale: "{scale}", method: dbat, seed: "{seed}", n_rooms: "{n_rooms}",
             diversity_weight: "{dbat_weight}",
             train: {ref: data, where: {dataset: train}},
             eval: {ref: data, where: {dataset: eval}},
             unlabeled: {ref: data, where: {dataset: unlabeled}}}
  - name: study
    type: montezuma-diversity
    params:
      runs: [{ref: baselines, as: folder}, {ref: divdis, as: folder}, {ref: dbat, as: folder}]
      confirm: {ref: data, where: {dataset: confirm}}
  - name: report
    type: report
