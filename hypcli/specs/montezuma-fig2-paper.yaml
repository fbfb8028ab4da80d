# Montezuma Figure 2 at the paper's scale: 5 seeds, the Nature CNN, the full collection.
# Run: hyp sweep montezuma-fig2-paper   (--dry-run lists the cells and their cost)
# One cell per dataset, classifier and option, so cells run in parallel; the report pools them.
name: montezuma-fig2-paper
runs: runs/montezuma-paper
vars:
  scale: paper
axes:
  seed: [0, 1, 2, 3, 4]
  method: [cnn, standard, divdis]
  n_rooms: [1, 2, 3, 4, 5, 6, 7]
stages:
  - name: data                # the three datasets, collected once and shared by every cell
    type: collect-montezuma
    over: [dataset]
    axes: {dataset: [train, eval, unlabeled]}
    key: "{dataset}"
    params: {scale: "{scale}", dataset: "{dataset}"}
  - name: classifiers         # Figure 2: one classifier per room step count, seed and method
    type: montezuma-classifier
    over: [n_rooms, seed, method]
    key: "n{n_rooms}-{method}-s{seed}"
    params: {scale: "{scale}", method: "{method}", seed: "{seed}", n_rooms: "{n_rooms}",
             train: {ref: data, where: {dataset: train}},
             eval: {ref: data, where: {dataset: eval}},
             unlabeled: {ref: data, where: {dataset: unlabeled}}}
  - name: report
    type: report
