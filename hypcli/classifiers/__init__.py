"""Subgoal classifiers: one CNN, a standard ensemble, or a DivDis / D-BAT diverse ensemble.

`load_classifier_run(path)` is how every later stage opens a run:

    run = load_classifier_run("runs/classifiers/divdis-s0")
    run.domain, run.method, run.subgoals, run.k
    run.predict(obs_uint8, "CollectRedKey")   # (N, k) float32 probabilities
    run.predict_all(obs_uint8)                # {subgoal: (N, k)}, all members in one pass

Everything but the configs is imported on first use, so that the configs
(`hypcli.classifiers.config`, `hypcli.classifiers.archs`) come without torch.
"""

from hypcli.classifiers.archs import ARCHS
from hypcli.classifiers.config import METHODS, ClassifierConfig, resolve_config
from hypcli.lazy import lazy_attributes

__all__ = ["ARCHS", "METHODS", "ClassifierConfig", "ClassifierRun", "EnsembleCNN", "TrainingData",
           "dbat_disagreement", "divdis_mutual_information", "load_classifier_run",
           "load_training_data", "resolve_config", "train_classifiers"]

__getattr__ = lazy_attributes(__name__, {
    "dbat_disagreement": "losses", "divdis_mutual_information": "losses", "EnsembleCNN": "model",
    "ClassifierRun": "run", "load_classifier_run": "run",
    **dict.fromkeys(["TrainingData", "load_training_data", "train_classifiers"], "train")})
