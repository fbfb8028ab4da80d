"""Montezuma's ClimbDownLadder option on the shared option core.

`LadderEnv` is the env an option runs in: every reset places the player on one ladder top,
and a step pushes the new frame into the option's frame store and returns its handle as the
state (`StackFrames`). Losing a life ends the run (a terminal transition, reward 0): the
member's termination only fires while the player lives, since a death frame is no ladder base.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from hypcli.envs.ladders import Ladder
from hypcli.envs.montezuma import NUM_ACTIONS, START_LIVES, STACK, MontezumaSim
from hypcli.errors import HypError
from hypcli.options.dqn import DQNConfig
from hypcli.options.frames import StackFrames
from hypcli.options.option import Option, OptionSet
from hypcli.options.termination import Termination, classifier_terminations

SUBGOAL = "ClimbDownLadder"


class LadderEnv:
    """MontezumaSim from one ladder top, with gymnasium's reset/step and frame-store handles.

    `info` of a step names where the player is (room, x, y); `terminated` is a lost life.
    """

    def __init__(self, sim: MontezumaSim, ladder: Ladder, frames: StackFrames) -> None:
        self.sim, self.ladder, self.frames = sim, ladder, frames
        self.handle, self.dead = -1, False

    def reset(self) -> tuple[int, dict[str, Any]]:
        self.sim.load_room(self.ladder.top_room)
        self.sim.place(*self.ladder.top, settle=STACK)
        self.handle, self.dead = self.frames.store.start(self.sim.observation()), False
        return self.handle, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        self.sim.step(action)
        self.handle = self.frames.store.advance(self.sim.observation())
        p = self.sim.player()
        self.dead = p.dying or p.lives < START_LIVES
        return self.handle, 0.0, self.dead, False, {"room": p.room, "x": p.x, "y": p.y}

    def get_state(self) -> int:
        return self.handle

    def alive(self, handle: int) -> bool:
        """Whether the player lives in the state `handle` (a death ends the run at once)."""
        return not (self.dead and handle == self.handle)


class LivingTermination:
    """A termination that holds only where the player of its `LadderEnv` is alive."""

    def __init__(self, inner: Termination, env: LadderEnv) -> None:
        self.inner, self.env = inner, env
        self.name, self.subgoal = inner.name, inner.subgoal

    def holds(self, state: int) -> bool:
        return self.env.alive(state) and self.inner.holds(state)


def member_termination(run_folder: Path, member: int, env: LadderEnv) -> Termination:
    """Member `member` of a Montezuma ClimbDownLadder classifier run, as `env`'s termination."""
    from hypcli.classifiers import load_classifier_run

    run = load_classifier_run(run_folder)
    try:
        [term] = classifier_terminations(run, env.frames, (SUBGOAL,), (member,), domain="montezuma")
    except HypError as exc:
        raise HypError(f"{run_folder}: {exc}") from None
    return LivingTermination(term, env)


def ladder_option(sim: MontezumaSim, ladder: Ladder, run_folder: Path, member: int, dqn: DQNConfig,
                  arch: str, timeout: int) -> tuple[Option, LadderEnv]:
    """One DQN option from `ladder`'s top, terminated by a classifier member, over all 18 actions."""
    frames = StackFrames(dqn.replay_size, arch)
    env = LadderEnv(sim, ladder, frames)
    termination = member_termination(run_folder, member, env)
    options = OptionSet([termination], dqn, NUM_ACTIONS, frames, timeout, learning="separate")
    return options.options[0], env


def dqn_updates(option: Option) -> int:
    """The gradient updates the option's DQN has made."""
    return int(option.option_set.learner.agents[option.index].optim_t)
