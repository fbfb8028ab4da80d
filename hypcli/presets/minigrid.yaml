# MiniGrid DoorMultiKey classifiers: the authors' classifier, as far as the paper and their
# code (AnitadeMelloKoch/portable_options, MinigridCNN and DivDisClassifier) say.
# Copy this file, edit it and pass it with `hyp train-classifiers --preset my.yaml`;
# any option given on the command line overrides the value here.
domain: minigrid
arch: minigrid          # the authors' network: conv 5x5/2 + BN + max-pool 3/2, conv 3x3/2 + BN + max-pool 4/2, 750, dropout 0.1, 100, 2
members: 3              # ensemble members per subgoal (cnn always trains 1)
lr: 2.0e-4              # Adam learning rate (the paper's table; also the authors' config)
diversity_weight: 1.0e-4  # weight of the DivDis mutual-information term (and of D-BAT's term)
l2: 1.0e-4              # L2 regularisation, as Adam weight_decay (the paper's table; the authors' config has 5e-4)
batch_size: 32          # labeled samples per step (the authors' code)
unlabeled_batch_size: 32  # unlabeled samples per step (divdis, dbat)
epochs: 200             # passes over the labeled data (dbat: per member); the authors' MiniGrid agent config
class_weights: balanced # balanced: positives and negatives weigh the same; none: unweighted
patch_lookup: true      # the first two convolutions run on the data's distinct patches: the same
                        # network, float rounding aside, at a third (cnn) to a tenth (divdis) of
                        # the CPU per epoch (docs/benchmarks.md); --no-patch-lookup turns it off
