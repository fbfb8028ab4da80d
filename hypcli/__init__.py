"""hypcli: the `hyp` tool for learning subgoal hypotheses and using them as options."""

__version__ = "0.1.0"
