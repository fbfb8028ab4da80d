# Montezuma Figure 3 at the diversity study's winning setting, D-BAT at diversity weight 1,
# beside the paper's setting (DivDis at the paper's weights: diversity 3e-4, no marginal term)
# and the single CNN that Figure 3's claim is measured against. The study scale of
# montezuma-fig34-study (5,000 DQN steps per option, 20 executions, ladders 0, 5 and 11, room
# counts 1, 4 and 7), 5 seeds.
# It shares runs/montezuma-study with montezuma-fig2-study and montezuma-fig34-study: the
# datasets, the cnn and divdis classifiers and their options are the same cells, so whichever
# spec ran first computed them; only the D-BAT stages are this spec's own.
# Run: hyp sweep montezuma-fig3-dbat   (--dry-run lists the cells and their cost)
name: montezuma-fig3-dbat
runs: runs/montezuma-study
vars:
  scale: study
axes:
  dbat_weight: [1]            # D-BAT's diversity weight: the diversity study's winner
  seed: [0, 1, 2, 3, 4]
  method: [cnn, divdis]
  n_rooms: [1, 4, 7]
  ladder: [0, 5, 11]
stages:
  - name: data                # the three datasets, collected once and shared by every cell
    type: collect-montezuma
    over: [dataset]
    axes: {dataset: [train, eval, unlabeled]}
    key: "{dataset}"
    params: {scale: "{scale}", dataset: "{dataset}"}
  - name: classifiers         # the paper's setting and its baseline: cnn, divdis at 3e-4
    type: montezuma-classifier
    over: [n_rooms, seed, method]
    key: "n{n_rooms}-{method}-s{seed}"
    params: {scale: "{scale}", method: "{method}", seed: "{seed}", n_rooms: "{n_rooms}",
             train: {ref: data, where: {dataset: train}},
             eval: {ref: data, where: {dataset: eval}},
             unlabeled: {ref: data, where: {dataset: unlabeled}}}
  - name: dbat                # the diversity study's winner: D-BAT at weight 1
    type: montezuma-classifier
    over: [dbat_weight, n_rooms, seed]
    key: "n{n_rooms}-dbat-w{dbat_weight}-s{seed}"
    params: {scale: "{scale}", method: dbat, seed: "{seed}", n_rooms: "{n_rooms}",
             diversity_weight: "{dbat_weight}",
             train: {ref: data, where: {dataset: train}},
             eval: {ref: data, where: {dataset: eval}},
             unlabeled: {ref: data, where: {dataset: unlabeled}}}
  - name: policy              # Figure 3: an option per ladder top and best member
    type: montezuma-policy
    over: [n_rooms, seed, method, ladder]
    key: "n{n_rooms}-{method}-s{seed}-L{ladder}"
    params: {scale: "{scale}", ladder: "{ladder}", classifier: {ref: classifiers}}
  - name: dbat-policy
    type: montezuma-policy
    over: [dbat_weight, n_rooms, seed, ladder]
    key: "n{n_rooms}-dbat-w{dbat_weight}-s{seed}-L{ladder}"
    params: {scale: "{scale}", ladder: "{ladder}", classifier: {ref: dbat}}
  - name: report
    type: report
