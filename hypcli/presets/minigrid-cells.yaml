# MiniGrid DoorMultiKey classifiers that transfer to new layouts (ours, not the paper's).
# The network sees each 10 px grid cell on its own (the 2 px padding cropped, a 10x10 stride-10
# convolution, a 1x1 convolution) and its head takes each feature's maximum over all cells, so
# it cannot tie a subgoal to where seed 0's door or keys happen to be, where a flattening head
# can (docs/decisions.md, "Classifiers").
domain: minigrid
arch: cells-max         # see hypcli/classifiers/model.py ARCHS
members: 3
lr: 1.0e-3
diversity_weight: 1.0e-4  # the paper's
l2: 1.0e-4              # the paper's
batch_size: 64
unlabeled_batch_size: 64
epochs: 15
class_weights: balanced
