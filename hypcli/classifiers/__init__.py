"""Subgoal classifiers: one CNN, a standard ensemble, or a DivDis / D-BAT diverse ensemble.

`load_classifier_run(path)` is how every later stage opens a run:

    run = load_classifier_run("runs/classifiers/divdis-s0")
    run.domain, run.method, run.subgoals, run.k
    run.predict(obs_uint8, "CollectRedKey")   # (N, k) float32 probabilities
    run.predict_all(obs_uint8)                # {subgoal: (N, k)}, all members in one pass
"""

from hypcli.classifiers.config import METHODS, ClassifierConfig, resolve_config
from hypcli.classifiers.losses import dbat_disagreement, divdis_mutual_information
from hypcli.classifiers.model import ARCHS, EnsembleCNN
from hypcli.classifiers.run import ClassifierRun, load_classifier_run
from hypcli.classifiers.train import TrainingData, load_training_data, train_classifiers

__all__ = ["ARCHS", "METHODS", "ClassifierConfig", "ClassifierRun", "EnsembleCNN", "TrainingData",
           "dbat_disagreement", "divdis_mutual_information", "load_classifier_run",
           "load_training_data", "resolve_config", "train_classifiers"]
