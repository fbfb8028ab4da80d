"""DoorMultiKey's options on the shared option core: terminations and an option set per task.

The terminations are a classifier run's members (k per subgoal) or the ground-truth predicates;
the options act over MiniGrid's full action set and read frames rendered from compact states.
"""

from __future__ import annotations

from pathlib import Path

from hypcli.envs.predicates import MINIGRID_SUBGOALS
from hypcli.envs.render import LayoutRenderer
from hypcli.errors import HypError
from hypcli.options.dqn import DQNConfig
from hypcli.options.frames import GridFrames
from hypcli.options.option import OptionSet
from hypcli.options.termination import Termination, classifier_terminations, perfect_terminations

N_ACTIONS = 7
"""MiniGrid's full action set: left, right, forward, pickup, drop, toggle, done."""


def load_terminations(classifiers: Path | None, renderer: LayoutRenderer,
                      subgoals: tuple[str, ...] | None = None) -> tuple[list[Termination], str]:
    """Terminations from a classifier run (k per subgoal), or ground truth when `classifiers` is None.

    Returns them with the source's method name ('perfect' for ground truth).
    """
    if subgoals is not None:
        missing = [s for s in subgoals if s not in MINIGRID_SUBGOALS]
        if missing:
            raise HypError(f"unknown subgoal '{missing[0]}'; known: {', '.join(MINIGRID_SUBGOALS)}")
    if classifiers is None:
        return perfect_terminations(renderer.layout, subgoals or MINIGRID_SUBGOALS), "perfect"
    from hypcli.classifiers import load_classifier_run

    run = load_classifier_run(Path(classifiers))
    return classifier_terminations(run, GridFrames(renderer), subgoals), str(run.method)


def make_options(terminations: list[Termination], dqn: DQNConfig, renderer: LayoutRenderer,
                 timeout: int, learning: str = "intra") -> OptionSet:
    """DoorMultiKey options over its full action set, on frames rendered from compact states."""
    return OptionSet(terminations, dqn, N_ACTIONS, GridFrames(renderer), timeout, learning)
