"""The options' settings: the DQN under every option (`DQNConfig`, built by
`hypcli.options.dqn`) and `hyp train-options`'s, apart from the learners so that the CLI reads
them without importing torch."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from hypcli.envs.predicates import MINIGRID_SUBGOALS
from hypcli.errors import HypError
from hypcli.options.exploration import COUNT_OVER, EXPLORATION
from hypcli.provenance import NEUTRAL
from hypcli.validation import Count, Fraction, NonNegative, Positive, Range, Seed, check, one_of

TORSOS = ("frames", "tiles")
"""What a DoorMultiKey Q-network's grid torso reads: rendered frames, or tile-id grids."""


@dataclass
class DQNConfig:
    """pfrl DQN settings; the defaults are the paper's MiniGrid preset but for three deviations,
    each measured on the test tasks 3-9 (docs/decisions.md).

    Exploration: the random branch of epsilon-greedy is the `FrontierExplorer` over poses,
    not a uniform action (`exploration="uniform"` is the paper's): uniform actions rarely
    carry the red key to the door.

    Epsilon decays from an option's first reward, not from its first step
    (`epsilon_from_reward`; the paper's is False): an option whose subgoal lies beyond the door
    would otherwise spend its exploration before the door first opens. `epsilon_rewards`
    starts the decay at a later reward instead (spec doormultikey-epsilon-rewards).

    The paper's target-update interval of 10 is not a multiple of the update interval 4,
    which pfrl requires. The nearest legal value, 8, is not sound here: so short an
    interval makes the greedy policy flip between nearly equal Q-values from one update to
    the next, and option chains failed more often at 8 and 40 than at 200. So the default is
    200. Montezuma keeps 8 (not re-measured there).
    """

    lr: Positive = 2.5e-4
    """Adam learning rate."""
    gamma: Fraction = 0.9
    """Discount factor."""
    batch_size: Count = 32
    """Transitions per DQN update."""
    update_interval: Count = 4
    """Env steps between DQN updates."""
    target_update_interval: Count = 200
    """DQN target sync interval, a multiple of the update interval 4 (paper: 10; 8 and 40 measured
    unstable)."""
    replay_size: Count = 100_000
    """Transitions the replay buffer holds."""
    replay_start_size: Count = 1_000
    """Transitions before DQN updates start."""
    epsilon_start: Fraction = 1.0
    """Epsilon of epsilon-greedy at the first step."""
    epsilon_end: Fraction = 0.01
    """Epsilon of epsilon-greedy after the decay."""
    epsilon_decay_steps: Count = 8_000
    """Epsilon 1 -> 0.01 over this many steps."""
    hidden: Count = 128
    """Units of the Q-network's hidden layer (DoorMultiKey 128; Montezuma takes its scale's)."""
    count_bonus: NonNegative = 0.0
    """Exploration bonus b / sqrt(visits + 1) in the options' pseudo-reward (authors: 1e-4)."""
    count_over: str = "pose"
    """What the count bonus and the frontier explorer count: pose (cell, direction, carried key,
    door) or frame (the whole state)."""
    exploration: str = "frontier"
    """The random branch of the options' epsilon-greedy: frontier (walk to the nearest untried
    action of a counted state) or uniform."""
    explorer_seeks_goal: bool = field(default=True, metadata={NEUTRAL: True})
    """The frontier explorer counts the state an episode ends in as unexplored, and so walks to the
    goal once all else is tried (hypcli.options.exploration). It alone then solves the test tasks,
    and an option at epsilon 1 does too: turn it off to test what terminations and options add."""
    epsilon_from_reward: bool = True
    """Start an option's epsilon decay only once it is rewarded (its subgoal reached by a step it
    learns from: any option's, with intra-option learning; the flat DQN: the goal)."""
    epsilon_rewards: Count = field(default=1, metadata={NEUTRAL: 1})
    """With `epsilon_from_reward`: the reward count that starts the decay (1: the first; 10
    measured worse on tasks 3-9)."""
    torso: str = field(default="frames", metadata={NEUTRAL: "frames"})
    """What the options' and the flat DQN's networks read in DoorMultiKey: rendered frames, or
    tile-id grids (`TileTorso`: the same function and gradients up to float rounding, fewer
    CPU-seconds a step; docs/benchmarks.md). Off by default until the figures are rerun with it.
    Montezuma's options read frame stacks only."""

    def __post_init__(self) -> None:
        one_of("count_over", self.count_over, COUNT_OVER)
        one_of("exploration", self.exploration, EXPLORATION)
        one_of("torso", self.torso, TORSOS)
        check(self)
        check_update_intervals(self)

    @classmethod
    def preset(cls, domain: str) -> DQNConfig:
        """The paper's presets: MiniGrid decays epsilon over 8e3 steps, Montezuma over 4e5 (and
        keeps the target interval 8, uniform exploration and pfrl's decay from the first step,
        which its results were measured with)."""
        if domain == "montezuma":
            return cls(epsilon_decay_steps=400_000, target_update_interval=8, exploration="uniform",
                       count_over="frame", epsilon_from_reward=False)
        return cls()


def check_update_intervals(config: DQNConfig) -> None:
    """Refuse a target-update interval that is not a multiple of the update interval (pfrl
    requires it, and the intra-option learner syncs on the same count)."""
    if config.target_update_interval % config.update_interval:
        raise HypError(f"target update interval {config.target_update_interval} must be a multiple of "
                       f"the update interval {config.update_interval} (pfrl requires it)")


LEARNING = ("intra", "separate")
"""The option learners: intra-option Q-learning (shared) or one DQN per option."""


@dataclass
class TrainOptionsConfig:
    """What `hyp train-options` needs. `classifiers=None` trains ground-truth (`perfect`) options."""

    out: Path
    """Output folder."""
    classifiers: Path | None = None
    """A classifier run (`hyp train-classifiers`); omit for ground-truth (perfect) options."""
    task_seed: Seed = 3
    """The task (layout seed) to train in."""
    steps: Count = 20_000
    """Env steps of training per option."""
    seed: Seed = 0
    """Seed of networks, exploration and replay."""
    timeout: Count = 50
    """Option timeout T_o in steps."""
    eval_episodes: Count = 100
    """Evaluation executions per option."""
    eval_epsilon: Fraction = 0.05
    """Epsilon of the evaluation executions."""
    chain_starts: Fraction = 0.5
    """Fraction of training executions that start where an option of another subgoal fired (the
    rest start at the task's start state)."""
    learning: str = "intra"
    """How options learn: intra (every option from every step, one shared replay) or separate
    (each option from its own executions)."""
    subgoals: tuple[str, ...] | None = None
    """Comma-separated subset of subgoals."""
    grid_size: Annotated[int, Range(6)] = 8
    """Side of the DoorMultiKey grid."""
    dqn: DQNConfig = field(default_factory=DQNConfig)
    """The options' DQN settings."""
    force: bool = False
    """Overwrite an existing output folder."""

    def __post_init__(self) -> None:
        one_of("option learning", self.learning, LEARNING)
        check(self)
        if self.subgoals is not None:
            if not self.subgoals:
                raise HypError("no subgoals given; name one or more, or leave the setting out "
                               "for all")
            for subgoal in self.subgoals:
                one_of("subgoal", subgoal, MINIGRID_SUBGOALS)
