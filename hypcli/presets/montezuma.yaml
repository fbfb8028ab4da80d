# Montezuma's Revenge ClimbDownLadder classifiers: the paper's hyperparameters.
# Copy this file, edit it and pass it with `hyp train-classifiers --preset my.yaml`;
# any option given on the command line overrides the value here.
domain: montezuma
arch: nature            # Nature-DQN-like CNN on 4x84x84 stacks of grey frames
members: 6              # ensemble members per subgoal (cnn always trains 1)
lr: 5.0e-4              # Adam learning rate
diversity_weight: 3.0e-4  # weight of the DivDis mutual-information term (and of D-BAT's term)
l2: 5.0e-4              # L2 regularisation, as Adam weight_decay
batch_size: 64          # labeled samples per step
unlabeled_batch_size: 64  # unlabeled samples per step (divdis, dbat)
epochs: 30              # passes over the labeled data (dbat: per member); not given by the paper
class_weights: balanced # balanced: positives and negatives weigh the same; none: unweighted
