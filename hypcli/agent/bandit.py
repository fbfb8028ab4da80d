"""A second selection rule: the controller picks a subgoal, a Thompson-sampling bandit its member.

With `selection="bandit"` the PPO controller chooses among the subgoals only, and which of a
subgoal's members runs is drawn by Thompson sampling from a Beta posterior per member, as the
authors' `BayesianWeighting` weights an option's heads by their successes and failures.

An execution succeeds when its member fired (the option reached a state its hypothesis calls
the subgoal) and the episode it belongs to later ended with task reward; it fails when it
timed out, or when the episode ended without reward. Executions are scored at the end of
their episode. With a `discount` below 1, a fired execution of a rewarded episode counts as
`discount ** d` of a success and the rest of a failure, d being the env steps from its end to
the reward: a member that stops next to the subgoal, whose work a later option then finishes,
earns less than one that stops where the subgoal holds. Members whose hypothesis already holds
are not drawn (choice masking), and a subgoal none of whose members may run is masked for the
controller.
"""

from __future__ import annotations

import numpy as np


class MemberBandit:
    """Beta(1 + successes, 1 + failures) per member, one Thompson draw per choice of a subgoal.

    `names` are the skills' names, 'Subgoal/member'; members group by their subgoal, in order
    of first appearance.
    """

    def __init__(self, names: list[str], seed: int, discount: float = 1.0) -> None:
        subgoals = list(dict.fromkeys(n.split("/")[0] for n in names))
        self.subgoals = subgoals
        self.groups = [[i for i, n in enumerate(names) if n.split("/")[0] == s] for s in subgoals]
        self.discount = discount
        counts = np.int64 if discount == 1 else np.float64  # whole successes, as records always had
        self.successes = np.zeros(len(names), dtype=counts)
        self.failures = np.zeros(len(names), dtype=counts)
        self.rng = np.random.default_rng(seed)
        self.pending: list[tuple[int, bool, int]] = []  # this episode's (member, fired, env step it ended)

    def allowed(self, fires: np.ndarray | None) -> np.ndarray:
        """Per subgoal, whether some member may run (with masking: one that does not hold)."""
        if fires is None:
            return np.ones(len(self.groups), dtype=bool)
        return np.array([not fires[g].all() for g in self.groups], dtype=bool)

    def choose(self, group: int, fires: np.ndarray | None) -> int:
        """The member of subgoal `group` to run: the highest of one Beta draw per runnable member."""
        members = [i for i in self.groups[group] if fires is None or not fires[i]] or self.groups[group]
        draws = self.rng.beta(1 + self.successes[members], 1 + self.failures[members])
        return members[int(np.argmax(draws))]

    def executed(self, member: int, fired: bool, step: int = 0) -> None:
        """Member `member` ran and ended at env step `step`; scored when its episode ends."""
        self.pending.append((member, bool(fired), int(step)))

    def episode_end(self, rewarded: bool, step: int = 0) -> None:
        """Score the episode's executions, the episode having ended at env step `step`: fired
        ones succeed (by `discount ** steps to the reward`) when it was rewarded."""
        for member, fired, end in self.pending:
            credit = self.discount ** (step - end) if fired and rewarded else 0.0
            self.successes[member] += credit  # whole counts when the discount is 1
            self.failures[member] += 1 - credit
        self.pending = []

    def means(self) -> np.ndarray:
        """Each member's posterior mean success rate."""
        return (1 + self.successes) / (2 + self.successes + self.failures)
