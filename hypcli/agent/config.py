"""`hyp run-agent`'s settings: the agent's and its PPO controller's, apart from the agent
(`hypcli.agent.hierarchical`) so that the CLI reads them without importing torch."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Annotated

from hypcli.errors import HypError
from hypcli.options.config import LEARNING, DQNConfig
from hypcli.provenance import NEUTRAL
from hypcli.validation import Count, Fraction, NonNegative, Positive, Range, Seed, check, one_of

METHODS = ("perfect", "cnn", "standard", "divdis", "planted", "flat-dqn", "flat-ppo")
SELECTIONS = ("ppo", "bandit")
"""Who picks a subgoal's member: the PPO controller itself, or a Thompson-sampling bandit."""


@dataclass
class PPOConfig:
    """The paper's high-level PPO settings (lr is not given there; 2.5e-4 as for the options)."""

    lr: Positive = 2.5e-4
    """Adam learning rate."""
    gamma: Fraction = 0.9
    """Discount factor of the controller, per decision."""
    lambd: Fraction = 0.97
    """GAE lambda."""
    entropy_coef: NonNegative = 0.01
    """Weight of the entropy bonus."""
    update_interval: Count = 100
    """Decisions between PPO updates."""
    batch_size: Count = 64
    """Decisions per minibatch."""
    epochs: Count = 10
    """Passes over each update's decisions."""
    clip_eps: Positive = 0.2
    """PPO clipping range of the probability ratio."""
    max_grad_norm: Positive = 1.0
    """Gradients are clipped to this norm."""
    obs_clip_threshold: Positive = 5.0
    """Normalised frames are clipped to +- this."""
    hidden: Count = 128
    """Units of the policy-value network's hidden layer."""
    standardize_advantages: bool = False
    """Standardise each update's advantages (pfrl's default; ours until the page
    minigrid-raw-advantages). Before any task reward they are the value net's noise scaled to
    unit size, and the choice drifts on them, starving options; raw, the entropy bonus keeps it
    even until reward comes (docs/decisions.md). flat-dqn has no PPO and ignores it."""

    def __post_init__(self) -> None:
        check(self)


@dataclass
class AgentConfig:
    """What `hyp run-agent` needs. `steps` is the budget in env steps (primitive actions), the
    pretraining of `options_dir` included; `learning` is how options learn ('intra' or
    'separate'), `mask` removes options whose hypothesis holds from the controller's choice,
    `random_start` resets keys at random (`DoorMultiKeyEnv`). The option timeout is the
    authors' 10: on tasks 3-9 (spec doormultikey-agent-settings, 60k steps) the perfect agent
    passed 0.85 final mean reward on 3 tasks at 10 and on 1 at 50. With `checkpoint`, the
    whole agent is saved at the first episode end after every `checkpoint_every` env steps,
    on Ctrl-C and at the end, so a killed run resumes (`resume`) to the records an
    uninterrupted run would have written."""

    method: str
    """divdis, standard, cnn, perfect, planted, flat-dqn or flat-ppo."""
    out: Path
    """Output folder."""
    classifiers: Path | None = None
    """The classifier run whose members become options (divdis, standard, cnn)."""
    task_seed: Seed = 3
    """The task (layout seed); use seeds the classifiers never saw (3-9)."""
    steps: Count = 200_000
    """Env steps in all, option pretraining (--options) included."""
    seed: Seed = 0
    """Seed of networks, exploration and replay."""
    timeout: Count = 10
    """Option timeout T_o in steps."""
    learning: str = "intra"
    """How options learn: intra (every option from every step, one shared replay) or separate
    (each option from its own executions)."""
    mask: bool = True
    """Hide options whose hypothesis holds from the controller."""
    random_start: bool = False
    """Reset keys to random left-room cells, each carried w.p. 0.1 (the authors' resets)."""
    options_dir: Path | None = None
    """Start the options from `hyp train-options` output (its options/ folder or the run); its env
    steps count against --steps."""
    grid_size: Annotated[int, Range(6)] = 8
    """Side of the DoorMultiKey grid."""
    max_episode_steps: Count | None = None
    """Episode step limit, the same for every method (default: the env's, 10 x size^2)."""
    checkpoint: bool = True
    """Save the whole agent while it trains, so that a killed run resumes."""
    checkpoint_every: Count = 10_000
    """Save a checkpoint at the first episode end after every this many env steps (and on
    Ctrl-C)."""
    resume: bool = False
    """Continue the run in --out up to --steps."""
    force: bool = False
    """Overwrite an existing output folder."""
    dqn: DQNConfig = field(default_factory=DQNConfig)
    """The options' DQN settings."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """The controller's PPO settings."""
    planted_k: Count = field(default=3, metadata={NEUTRAL: 3})
    """planted: members per subgoal, one of them the true predicate."""
    decoys: str = field(default="mixed", metadata={NEUTRAL: "mixed"})
    """planted: the decoy kinds, mixed or comma-separated from location, other, shifted, never,
    always."""
    selection: str = field(default="ppo", metadata={NEUTRAL: "ppo"})
    """Who picks a subgoal's member: ppo (the controller chooses among all options) or bandit
    (the controller chooses a subgoal, a Thompson-sampling bandit its member)."""
    bandit_discount: Fraction = field(default=1.0, metadata={NEUTRAL: 1.0})
    """bandit: a fired member of a rewarded episode earns this to the power of the env steps from
    its end to the reward (1: a whole success, however far the reward)."""
    policies: Count = field(default=1, metadata={NEUTRAL: 1})
    """Options per termination, each with its own policy (3 with perfect: the redundancy
    control, more policies without a better hypothesis)."""

    def __post_init__(self) -> None:
        one_of("method", self.method, METHODS)
        one_of("option learning", self.learning, LEARNING)
        one_of("selection", self.selection, SELECTIONS)
        check(self)
        if self.method.startswith("flat-") and self.selection == "bandit":
            raise HypError(f"{self.method} has no options for a bandit to choose among")
        if self.bandit_discount != 1 and self.selection != "bandit":
            raise HypError("the bandit discount applies to selection bandit only")
        if self.method.startswith("flat-") and (self.classifiers is not None or
                                                self.options_dir is not None):
            raise HypError(f"{self.method} uses primitive actions: drop --classifiers/--options")
        if self.method == "perfect" and self.classifiers is not None:
            raise HypError("perfect uses the ground-truth subgoals: drop --classifiers")
        if self.method == "planted" and self.classifiers is not None:
            raise HypError("planted builds its own hypotheses: drop --classifiers")
        if self.method not in ("perfect", "planted", "flat-dqn", "flat-ppo") and self.classifiers is None:
            raise HypError(f"method {self.method} needs --classifiers (a classifier run)")
