# MiniGrid DoorMultiKey classifiers at demo scale: the paper's ensemble (3 members, its
# diversity weight and L2) with the small CNN and a higher learning rate, so that all 5 subgoals
# train in about a minute on 2 cores. Use the `minigrid` preset to reproduce the paper.
domain: minigrid
arch: small             # 16-32 filters and a 128-unit layer instead of Nature-DQN's 32-64-64 and 512
members: 3
lr: 1.0e-3              # the paper: 2e-4, with the larger network and more epochs
diversity_weight: 1.0e-4
l2: 1.0e-4
batch_size: 64
unlabeled_batch_size: 64
epochs: 15
class_weights: balanced
