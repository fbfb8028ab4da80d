"""Options: a hypothesis (classifier member or ground truth) as termination, a DQN, a timeout."""

from hypcli.options.dqn import DQNConfig
from hypcli.options.frames import Frames, GridFrames, StackFrames
from hypcli.options.option import Execution, Option, OptionSet
from hypcli.options.termination import (ClassifierTermination, PredicateTermination, Termination,
                                        classifier_terminations, perfect_terminations)

__all__ = ["ClassifierTermination", "DQNConfig", "Execution", "Frames", "GridFrames", "Option", "OptionSet",
           "PredicateTermination", "StackFrames",
           "Termination", "classifier_terminations", "perfect_terminations"]
