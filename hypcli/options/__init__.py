"""Options: a hypothesis (classifier member or ground truth) as termination, a DQN, a timeout.

Everything but `DQNConfig` is imported on first use, so that the options' settings
(`hypcli.options.config`) come without torch."""

from hypcli.lazy import lazy_attributes
from hypcli.options.config import DQNConfig

__all__ = ["ClassifierTermination", "DQNConfig", "Execution", "Frames", "GridFrames", "Option", "OptionSet",
           "PredicateTermination", "StackFrames",
           "Termination", "classifier_terminations", "perfect_terminations"]

__getattr__ = lazy_attributes(__name__, {
    **dict.fromkeys(["Frames", "GridFrames", "StackFrames"], "frames"),
    **dict.fromkeys(["Execution", "Option", "OptionSet"], "option"),
    **dict.fromkeys(["ClassifierTermination", "PredicateTermination", "Termination",
                     "classifier_terminations", "perfect_terminations"], "termination")})
