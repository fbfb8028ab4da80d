"""The Montezuma experiments' settings: the classifier experiment's (Figure 2) and the policy
experiment's (Figures 3 and 4), with their scales; apart from the cells
(`hypcli.experiments.stages.montezuma.classifier`, `.policy`) so that the CLI reads them
without importing torch."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

from hypcli.envs.ladders import BASE_ROOMS, LADDERS, LADDER_ROOMS, PAPER_ROOM_STEPS
from hypcli.envs.montezuma import check_room
from hypcli.errors import HypError, known
from hypcli.options.config import DQNConfig
from hypcli.validation import Count, NonNegative, Seed, check, one_of

EXPERIMENT_METHODS = ("cnn", "standard", "divdis", "dbat")
DEFAULT_METHODS = ("cnn", "standard", "divdis")


@dataclass(frozen=True)
class Collection:
    """How densely `hyp collect montezuma` samples each room (see MontezumaCollectConfig)."""

    offset: int = 14
    placement_steps: int = 6
    explore_episodes: int = 16
    explore_steps: int = 40


@dataclass(frozen=True)
class Scale:
    """Everything a scale fixes: network, training length and the density of the datasets.

    Training length is `epochs` passes over the labeled data or, with `steps`, about that many
    gradient steps per cell (ceil(steps / steps per epoch) epochs), so every room count gets
    the same number of updates. Learning rate 5e-4, diversity weight 3e-4, L2 5e-4, 6 members
    and batch size 64 always come from the Montezuma preset (the paper's values).
    """

    arch: str
    epochs: int | None
    steps: int | None
    train: Collection
    eval: Collection
    unlabeled: Collection

    def cell_epochs(self, train_states: int, batch_size: int) -> int:
        if self.epochs is not None:
            return self.epochs
        assert self.steps is not None
        return max(1, -(-self.steps // -(-train_states // batch_size)))


CLASSIFIER_SCALES: dict[str, Scale] = {
    # The paper's networks (Nature-DQN CNN), the authors' 130 epochs per step, the full
    # collection.
    "paper": Scale(arch="nature", epochs=130, steps=None, train=Collection(), eval=Collection(),
                   unlabeled=Collection()),
    # ~10 minutes on 2 shared CPU cores: the small CNN, 60 gradient steps per cell (about 9
    # epochs of one room, 3 of seven), and sparser data in every room.
    "demo": Scale(arch="small", epochs=None, steps=60,
                  train=Collection(offset=6, placement_steps=3, explore_episodes=4, explore_steps=25),
                  eval=Collection(offset=6, placement_steps=2, explore_episodes=3, explore_steps=20),
                  unlabeled=Collection(offset=4, placement_steps=2, explore_episodes=4,
                                       explore_steps=20)),
    # The diversity study: the demo's network and data, 5x its training (300 gradient steps
    # per cell), so that one room is learned at all.
    "study": Scale(arch="small", epochs=None, steps=300,
                   train=Collection(offset=6, placement_steps=3, explore_episodes=4, explore_steps=25),
                   eval=Collection(offset=6, placement_steps=2, explore_episodes=3, explore_steps=20),
                   unlabeled=Collection(offset=4, placement_steps=2, explore_episodes=4,
                                        explore_steps=20)),
}


@dataclass
class MontezumaClassifierConfig:
    """One classifier experiment (Figure 2): a scale, the seeds and methods, the room steps, a
    folder. `epochs`, `arch`, `members` and the two weights override the scale and the preset."""

    out: Path = Path("runs/montezuma-classifier")
    """Run folder (resumed if it exists)."""
    scale: str = "demo"
    """demo (~10 min on 2 CPU cores), study (the diversity study's) or paper."""
    seeds: tuple[Seed, ...] = (0, 1, 2)
    """Classifier seeds."""
    methods: tuple[str, ...] = DEFAULT_METHODS
    """Methods, a subset of cnn, standard, divdis and dbat."""
    rooms: tuple[int | tuple[int, ...], ...] = PAPER_ROOM_STEPS
    """Labeled rooms in the order they are added, one room or a group of rooms per step ('+'
    joins the rooms of one step: 1,2+6,0+4+10)."""
    room_counts: tuple[int, ...] | None = None
    """Train only after these numbers of steps, e.g. 1,7."""
    epochs: Count | None = None
    """Fixed epochs per cell, overriding the scale's."""
    arch: str | None = None
    """Network, overriding the scale's (see hypcli/classifiers/model.py ARCHS)."""
    members: Count | None = None
    """Members per ensemble, overriding the preset's 6."""
    diversity_weight: NonNegative | None = None
    """Weight of the DivDis (or D-BAT) diversity term, overriding the preset's 3e-4."""
    marginal_weight: NonNegative | None = None
    """Weight of DivDis's marginal regulariser, overriding the preset's 0."""
    threads: Count = 1
    """torch threads."""
    force: bool = False
    """Discard the run in the folder and start over."""
    show_progress: bool = True
    """Show progress bars."""
    data: dict[str, str] | None = None
    """One cell's datasets by name (train, eval, unlabeled); the command and the sweep set it."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check every setting: a bad one raises a one-line HypError naming it, whichever way
        the config was made (the CLI, a sweep cell's YAML, a Python caller)."""
        check(self)
        self.resolved_scale()
        steps = tuple(tuple(check_room(r) for r in step) for step in self.room_steps())
        if not steps or not all(steps):
            raise HypError("no rooms given" if not steps else "a room step names no room")
        rooms = tuple(r for step in steps for r in step)
        for room in rooms:
            if room not in LADDER_ROOMS:
                raise HypError(f"room {room} has no ladder, so it cannot give labeled "
                               f"ClimbDownLadder data (ladder rooms: "
                               f"{', '.join(map(str, LADDER_ROOMS))})")
        if len(set(rooms)) != len(rooms):
            raise HypError(f"room order {','.join(map(str, rooms))} names a room twice")
        if not set(steps[0]) & set(BASE_ROOMS):
            raise HypError(f"the first step ({'+'.join(map(str, steps[0]))}) has no ladder base, "
                           f"so it gives no positives; start with one of "
                           f"{', '.join(map(str, BASE_ROOMS))}")
        counts = self.counts()
        if any(not 1 <= n <= len(steps) for n in counts) or len(set(counts)) != len(counts):
            raise HypError(f"room counts {','.join(map(str, counts))}: give distinct step counts "
                           f"from 1 to {len(steps)}")
        if not self.methods:
            raise HypError("no methods given")
        for method in self.methods:
            if method not in EXPERIMENT_METHODS:
                raise HypError(f"unknown method '{method}' for this experiment "
                               f"(known: {', '.join(EXPERIMENT_METHODS)})")
        if not self.seeds:
            raise HypError("no seeds given")
        if self.members == 1 and set(self.methods) - {"cnn"}:
            raise HypError("ensembles need at least 2 members")

    def room_steps(self) -> tuple[tuple[int, ...], ...]:
        """`rooms` as one tuple of rooms per step."""
        return tuple(tuple(r) if isinstance(r, (list, tuple)) else (r,) for r in self.rooms)

    def counts(self) -> tuple[int, ...]:
        """The numbers of steps after which the methods are trained."""
        return tuple(self.room_counts) if self.room_counts else tuple(range(1, len(self.rooms) + 1))

    def resolved_scale(self) -> Scale:
        scale = known(CLASSIFIER_SCALES, self.scale, "scale")
        if self.epochs is not None:
            scale = replace(scale, epochs=self.epochs, steps=None)
        return replace(scale, arch=self.arch or scale.arch)


@dataclass(frozen=True)
class PolicyScale:
    """What a scale fixes: the option budget, the executions and which cells are run.

    `seeds` / `room_counts` / `ladders` (indices into LADDERS) None means all that the
    classifier experiment has.
    """

    steps: int
    epsilon_decay_steps: int
    replay_size: int
    replay_start_size: int
    executions: int
    max_episode_steps: int
    arch: str
    room_counts: tuple[int, ...] | None
    ladders: tuple[int, ...] | None
    seeds: tuple[int, ...] | None
    hidden: int = 256
    """Units of the Q-network's hidden layer, on the convolutions of `arch`."""


POLICY_SCALES: dict[str, PolicyScale] = {
    # The paper: 300k steps per option, epsilon decaying over 4e5 steps, 100 executions, every
    # ladder top after every room addition, the Nature-DQN network.
    "paper": PolicyScale(steps=300_000, epsilon_decay_steps=400_000, replay_size=100_000,
                         replay_start_size=1_000, executions=100, max_episode_steps=100,
                         arch="nature", room_counts=None, ladders=None, seeds=None, hidden=512),
    # ~10 minutes on 2 shared CPU cores: 1,000 steps per option (epsilon over 1,333, the
    # paper's 4:3 ratio), 10 executions, seeds 0 and 1, room counts 1, 4 and 7, and three
    # ladders: room 1's left ladder (trained on from the first room), 2 -> 6 and 14 -> 22
    # (never trained on). 54 options.
    "demo": PolicyScale(steps=1_000, epsilon_decay_steps=1_333, replay_size=5_000,
                        replay_start_size=250, executions=10, max_episode_steps=60,
                        arch="small", room_counts=(1, 4, 7), ladders=(0, 5, 11), seeds=(0, 1)),
    # Figure 3 over the `study` classifiers: 5,000 steps per option, the fewest at which the
    # cnn option of room 1's ladders ended by its own member's firing in most executions (seed
    # 0, one room, 60-step episodes: 0/20, 0/20, 8/20 of the three ladders at 1,000 steps;
    # 20/20, 17/20, 20/20 at 5,000), the paper's 100-step episodes, 20 executions, the demo's ladders and room
    # counts, every seed of the classifier experiment.
    "study": PolicyScale(steps=5_000, epsilon_decay_steps=6_667, replay_size=10_000,
                         replay_start_size=250, executions=20, max_episode_steps=100,
                         arch="small", room_counts=(1, 4, 7), ladders=(0, 5, 11), seeds=None),
}


@dataclass
class MontezumaPolicyConfig:
    """One policy experiment (Figures 3 and 4): a scale, the classifier experiment it reads,
    seeds, a folder. `steps`, `executions`, `room_counts`, `ladders` and `max_episode_steps`
    override the scale (the tests use them to stay tiny)."""

    classifiers: Path = Path("runs/montezuma-classifier")
    """Run folder of `hyp montezuma-classifier` (of one option cell: its classifier cell's)."""
    out: Path = Path("runs/montezuma-policy")
    """Run folder (resumed if it exists)."""
    scale: str = "demo"
    """demo (~10 min on 2 CPU cores), study (Figure 3 over the study classifiers) or paper."""
    seeds: tuple[Seed, ...] | None = None
    """Classifier seeds; none given: the scale's, else every seed of the classifier experiment."""
    methods: tuple[str, ...] | None = None
    """Methods, a subset of cnn, standard, divdis and dbat (each with the diversity weight its
    classifier cells were trained at)."""
    steps: Count | None = None
    """DQN steps per option, overriding the scale's."""
    executions: Count | None = None
    """Executions per option, overriding the scale's."""
    room_counts: tuple[Count, ...] | None = None
    """Room step counts whose classifiers become options, overriding the scale's."""
    ladders: tuple[int, ...] | None = None
    """Ladder tops the options start from (indices into LADDERS), overriding the scale's."""
    max_episode_steps: Count | None = None
    """Step limit of one execution, overriding the scale's."""
    figure4_ladder: int | None = None
    """The ladder Figure 4 shows (default: the first)."""
    threads: Count = 1
    """torch threads."""
    force: bool = False
    """Discard the run in the folder and start over."""
    show_progress: bool = True
    """Show progress bars."""

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Check every setting that needs no classifier experiment: a bad one raises a one-line
        HypError naming it, whichever way the config was made."""
        check(self)
        ladders = self.scale_ladders()
        for i in ladders:
            if not 0 <= i < len(LADDERS):
                raise HypError(f"unknown ladder {i} (ladders are 0-{len(LADDERS) - 1}, "
                               f"see hypcli.envs.ladders.LADDERS)")
        if self.figure4_ladder is not None and self.figure4_ladder not in ladders:
            raise HypError(f"figure 4 ladder {self.figure4_ladder} is not one of this run's "
                           f"ladders ({', '.join(map(str, ladders))})")
        for m in self.methods or ():
            one_of("method", m, EXPERIMENT_METHODS)

    def scale_ladders(self) -> tuple[int, ...]:
        """The ladder tops the options start from: the scale's (with its override), else all."""
        ladders = self.resolved_scale().ladders
        return tuple(ladders) if ladders is not None else tuple(range(len(LADDERS)))

    def resolved_scale(self) -> PolicyScale:
        scale = known(POLICY_SCALES, self.scale, "scale")
        overrides = {k: getattr(self, k) for k in ("steps", "executions", "room_counts", "ladders",
                                                   "max_episode_steps") if getattr(self, k) is not None}
        return replace(scale, **overrides)

    def dqn(self) -> DQNConfig:
        scale = self.resolved_scale()
        return replace(DQNConfig.preset("montezuma"), replay_size=scale.replay_size,
                       replay_start_size=scale.replay_start_size,
                       epsilon_decay_steps=scale.epsilon_decay_steps, hidden=scale.hidden)
